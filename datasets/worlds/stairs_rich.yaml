# The `stairs` world with four times the marks per m^2 on every blob texture
# (walls 24, floor 16, steps 80, upper level 40): the texture-sensitivity
# variant of the multi-level experiment (experiments/flight, stairs_rich).
# The multi-level scene (paper Sec. VI-E, Fig. 11): a narrow frame 3 m wide
# with a lower floor (z = 0) and an upper level (z = 1.5 m) joined by ten
# steps of 0.3 m x 0.15 m. The drone starts on the lower level at x = y = 0,
# 1.2 m above the floor, facing +x (towards the stairs).
format: amloc-world
version: 1
name: stairs_rich
description: "richly textured (4x the marks of stairs): two floor levels joined by stairs inside a narrow 3 m frame"
texel_size: 0.005
start: {position: [0.0, 0.0, 1.2], yaw_deg: 0}
textures:
  wall: {type: blobs, base: 0.55, contrast: 0.35, density: 24, radius: [0.02, 0.08], shapes: mixed, seed: 21}
  floor: {type: blobs, base: 0.40, contrast: 0.30, density: 16, radius: [0.02, 0.07], shapes: mixed, seed: 22}
  ceiling: {type: noise, base: 0.80, contrast: 0.08, cell: 0.5, seed: 23}
  step: {type: blobs, base: 0.30, contrast: 0.40, density: 80, radius: [0.01, 0.04], shapes: squares, seed: 24}
  level: {type: blobs, base: 0.45, contrast: 0.35, density: 40, radius: [0.02, 0.06], shapes: mixed, seed: 25}
surfaces:
  - {type: room, name: frame, min: [-1.5, -1.5, 0.0], max: [9.5, 1.5, 4.5], texture: wall, floor_texture: floor, ceiling_texture: ceiling}
  - {type: box, name: step01, min: [3.0, -1.49, 0.0], max: [3.3, 1.49, 0.15], texture: step}
  - {type: box, name: step02, min: [3.3, -1.49, 0.0], max: [3.6, 1.49, 0.30], texture: step}
  - {type: box, name: step03, min: [3.6, -1.49, 0.0], max: [3.9, 1.49, 0.45], texture: step}
  - {type: box, name: step04, min: [3.9, -1.49, 0.0], max: [4.2, 1.49, 0.60], texture: step}
  - {type: box, name: step05, min: [4.2, -1.49, 0.0], max: [4.5, 1.49, 0.75], texture: step}
  - {type: box, name: step06, min: [4.5, -1.49, 0.0], max: [4.8, 1.49, 0.90], texture: step}
  - {type: box, name: step07, min: [4.8, -1.49, 0.0], max: [5.1, 1.49, 1.05], texture: step}
  - {type: box, name: step08, min: [5.1, -1.49, 0.0], max: [5.4, 1.49, 1.20], texture: step}
  - {type: box, name: step09, min: [5.4, -1.49, 0.0], max: [5.7, 1.49, 1.35], texture: step}
  - {type: box, name: step10, min: [5.7, -1.49, 0.0], max: [6.0, 1.49, 1.50], texture: step}
  - {type: box, name: upper_level, min: [6.0, -1.49, 0.0], max: [9.49, 1.49, 1.50], texture: level}
