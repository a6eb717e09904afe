# The `lab` world with four times the marks per m^2 on its barely textured
# surfaces (walls 6 instead of 1.5, floor 4 instead of 1; posters and
# furniture unchanged): the texture-sensitivity variant of the 360 degree
# turn (experiments/flight, lab360_rich). In `lab` the view toward +y from
# the start holds 20 landmarks (`amloc sim features --world lab --body
# 0,0,1.2,90 --no-recognition`), here 99.
# The paper's lab (Sec. VI-D, the 360 degree turn): a barely textured room of
# 8 x 6 x 3 m with sparse marks on walls and floor, two richly textured
# posters and some furniture. World z up, floor at z = 0; the drone starts at
# x = y = 0, 1.2 m above the floor, facing +x.
format: amloc-world
version: 1
name: lab_rich
description: "lab with 4x the wall and floor marks: 8 x 6 x 3 m room, two posters, a table and a cabinet"
texel_size: 0.005
start: {position: [0.0, 0.0, 1.2], yaw_deg: 0}
textures:
  wall: {type: blobs, base: 0.62, contrast: 0.30, density: 6, radius: [0.03, 0.10], shapes: mixed, seed: 11}
  floor: {type: blobs, base: 0.38, contrast: 0.25, density: 4, radius: [0.03, 0.08], shapes: mixed, seed: 12}
  ceiling: {type: uniform, base: 0.85}
  poster: {type: blobs, base: 0.5, contrast: 0.45, density: 40, radius: [0.01, 0.05], shapes: mixed, seed: 13}
  furniture: {type: blobs, base: 0.30, contrast: 0.35, density: 12, radius: [0.015, 0.06], shapes: squares, seed: 14}
surfaces:
  - {type: room, name: room, min: [-4.0, -3.0, 0.0], max: [4.0, 3.0, 3.0], texture: wall, floor_texture: floor, ceiling_texture: ceiling}
  # Posters 1 cm in front of the +x wall and the -y wall (normals into the room).
  - {type: plane, name: poster_east, origin: [3.99, 1.6, 0.9], u: [0.0, -1.2, 0.0], v: [0.0, 0.0, 0.9], texture: poster}
  - {type: plane, name: poster_south, origin: [-2.0, -2.99, 1.0], u: [1.2, 0.0, 0.0], v: [0.0, 0.0, 0.9], texture: poster}
  - {type: box, name: table, min: [1.5, 1.6, 0.0], max: [3.1, 2.4, 0.75], texture: furniture}
  - {type: box, name: cabinet, min: [-3.6, 1.8, 0.0], max: [-2.4, 2.6, 1.9], texture: furniture}
