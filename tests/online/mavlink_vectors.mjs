// Prints MAVLink v2 test vectors as JSON, encoded by the npm package
// node-mavlink (an implementation independent of ours), for
// tests/online/mavlink_codec_test.cc. Install it outside the repository:
//
//   npm install --prefix /work/npm-mavlink node-mavlink
//   node tests/online/mavlink_vectors.mjs [PREFIX] > tests/online/data/mavlink_vectors.json
//
// PREFIX (default $AMLOC_NODE_MAVLINK_PREFIX or /work/npm-mavlink) is the
// npm prefix holding node_modules/node-mavlink. Field values are given by
// their names in the MAVLink XML (snake_case); uint64 values as strings.
import { createRequire } from 'node:module';
import { existsSync } from 'node:fs';
import path from 'node:path';

const prefix = process.argv[2] || process.env.AMLOC_NODE_MAVLINK_PREFIX || '/work/npm-mavlink';
const modules = path.join(path.resolve(prefix), 'node_modules');
if (!existsSync(path.join(modules, 'node-mavlink'))) {
  console.error(`mavlink_vectors: node-mavlink not found under ${modules}`);
  process.exit(3);
}
const require = createRequire(path.join(modules, 'noop.js'));
const mav = require('node-mavlink');
const pkg = require('node-mavlink/package.json');
const { common, minimal } = mav;

const cases = [
  ['heartbeat_px4_offboard_armed', minimal.Heartbeat, 0, 1, 1,
    { custom_mode: 0x00060000, type: 2, autopilot: 12, base_mode: 129 + 28, system_status: 4, mavlink_version: 3 }],
  ['heartbeat_companion', minimal.Heartbeat, 255, 255, 191,
    { custom_mode: 0, type: 18, autopilot: 8, base_mode: 0, system_status: 4, mavlink_version: 3 }],
  ['heartbeat_ardupilot_guided', minimal.Heartbeat, 17, 1, 1,
    { custom_mode: 4, type: 2, autopilot: 3, base_mode: 217, system_status: 3, mavlink_version: 3 }],
  ['attitude', common.Attitude, 3, 1, 1,
    { time_boot_ms: 123456, roll: 0.0125, pitch: -0.25, yaw: 2.5, rollspeed: 0.001, pitchspeed: -0.002, yawspeed: 0.3 }],
  ['local_position_ned', common.LocalPositionNed, 4, 1, 1,
    { time_boot_ms: 987654, x: 1.5, y: -2.25, z: -1.2, vx: 0.1, vy: -0.05, vz: 0.02 }],
  ['command_long_arm', common.CommandLong, 5, 255, 190,
    { param1: 1, param2: 0, param3: 0, param4: 0, param5: 0, param6: 0, param7: 0, command: 400, target_system: 1, target_component: 1, confirmation: 0 }],
  ['command_long_set_mode_offboard', common.CommandLong, 6, 255, 190,
    { param1: 1, param2: 6, param3: 0, param4: 0, param5: 0, param6: 0, param7: 0, command: 176, target_system: 1, target_component: 1, confirmation: 2 }],
  ['command_long_takeoff', common.CommandLong, 7, 255, 190,
    { param1: 0, param2: 0, param3: 0, param4: NaN, param5: NaN, param6: NaN, param7: 1.5, command: 22, target_system: 1, target_component: 0, confirmation: 0 }],
  ['command_ack_accepted_truncated', common.CommandAck, 8, 1, 1,
    { command: 400, result: 0, progress: 0, result_param2: 0, target_system: 0, target_component: 0 }],
  ['command_ack_denied_extensions', common.CommandAck, 9, 1, 1,
    { command: 176, result: 2, progress: 0, result_param2: -7, target_system: 255, target_component: 190 }],
  ['set_position_target_body_velocity', common.SetPositionTargetLocalNed, 10, 255, 190,
    { time_boot_ms: 4321, x: 0, y: 0, z: 0, vx: 0.5, vy: -0.25, vz: -0.1, afx: 0, afy: 0, afz: 0, yaw: 0, yaw_rate: -0.2,
      type_mask: 1479, target_system: 1, target_component: 1, coordinate_frame: 9 }],
  ['set_position_target_position', common.SetPositionTargetLocalNed, 11, 255, 190,
    { time_boot_ms: 5000, x: 1, y: 2, z: -1.5, vx: 0, vy: 0, vz: 0, afx: 0, afy: 0, afz: 0, yaw: 0.75, yaw_rate: 0,
      type_mask: 2552, target_system: 1, target_component: 1, coordinate_frame: 1 }],
  ['vision_position_estimate_base', common.VisionPositionEstimate, 12, 255, 197,
    { usec: '1700000000123456', x: 1.25, y: -0.5, z: -1.75, roll: 0.01, pitch: -0.02, yaw: 1.2,
      covariance: new Array(21).fill(0), reset_counter: 0 }],
  ['vision_position_estimate_covariance', common.VisionPositionEstimate, 13, 255, 197,
    { usec: '42', x: -3, y: 4, z: -0.5, roll: 0, pitch: 0, yaw: -3.0,
      covariance: [0.01, 0, 0, 0, 0, 0, 0.01, 0, 0, 0, 0, 0.02, 0, 0, 0, 0.001, 0, 0, 0.001, 0, 0.004], reset_counter: 2 }],
  ['highres_imu_full', common.HighresImu, 16, 1, 1,
    { time_usec: '1234567890123', xacc: 0.125, yacc: -0.5, zacc: -9.80665, xgyro: 0.01, ygyro: -0.02, zgyro: 0.3,
      xmag: 0.21, ymag: -0.03, zmag: 0.45, abs_pressure: 1013.25, diff_pressure: 0.5, pressure_alt: 12.5,
      temperature: 31.5, fields_updated: 0x1FFF, id: 1 }],
  ['highres_imu_acc_gyro_truncated', common.HighresImu, 17, 1, 1,
    { time_usec: '2000000', xacc: 0, yacc: 0.75, zacc: -9.81, xgyro: 0, ygyro: 0, zgyro: -0.125,
      xmag: 0, ymag: 0, zmag: 0, abs_pressure: 0, diff_pressure: 0, pressure_alt: 0,
      temperature: 0, fields_updated: 0x003F, id: 0 }],
  ['statustext_short', common.StatusText, 14, 1, 1,
    { severity: 4, text: 'Offboard lost: hold', id: 0, chunk_seq: 0 }],
  ['statustext_full_length', common.StatusText, 15, 1, 1,
    { severity: 6, text: '0123456789abcdefghijABCDEFGHIJ0123456789abcdefghij', id: 3, chunk_seq: 1 }],
];

const out = { generator: `node-mavlink ${pkg.version}`, protocol: 'MAVLink v2, unsigned', vectors: [] };
for (const [name, clazz, seq, sysid, compid, fields] of cases) {
  const message = new clazz();
  for (const field of clazz.FIELDS) {
    if (!(field.source in fields)) throw new Error(`${name}: no value for ${field.source}`);
    let value = fields[field.source];
    if (field.type === 'uint64_t') value = BigInt(value);
    message[field.name] = value;
  }
  const protocol = new mav.MavLinkProtocolV2(sysid, compid);
  const bytes = protocol.serialize(message, seq);
  const json = {};
  for (const [k, v] of Object.entries(fields)) json[k] = Number.isNaN(v) ? 'NaN' : v;
  out.vectors.push({ name, message: clazz.MSG_NAME, msgid: clazz.MSG_ID, crc_extra: clazz.MAGIC_NUMBER,
    payload_length: clazz.PAYLOAD_LENGTH, seq, sysid, compid, fields: json, hex: bytes.toString('hex') });
}
console.log(JSON.stringify(out, null, 1));
