// The MAVLink v2 codec against byte-exact vectors from node-mavlink
// (tests/online/data/mavlink_vectors.json, made by mavlink_vectors.mjs), and
// the parser against garbage, truncation and corruption.
#include "amloc/online/mavlink_codec.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

namespace amloc::online::mavlink {
namespace {

using nlohmann::json;

std::string DataPath(const std::string& name) {
  return std::string(AMLOC_SOURCE_DIR) + "/tests/online/data/" + name;
}

json LoadVectors() {
  std::ifstream in(DataPath("mavlink_vectors.json"));
  EXPECT_TRUE(in.good());
  json j;
  in >> j;
  return j;
}

std::vector<uint8_t> FromHex(const std::string& hex) {
  std::vector<uint8_t> out;
  for (size_t i = 0; i + 1 < hex.size(); i += 2) {
    out.push_back(static_cast<uint8_t>(std::stoi(hex.substr(i, 2), nullptr, 16)));
  }
  return out;
}

float F(const json& v) {
  if (v.is_string() && v.get<std::string>() == "NaN") return std::nanf("");
  return v.get<float>();
}

// The payload (untruncated) of a vector, from its fields, through our structs.
std::vector<uint8_t> PackFromFields(const std::string& message, const json& f) {
  if (message == "HEARTBEAT") {
    Heartbeat m;
    m.custom_mode = f["custom_mode"];
    m.type = f["type"];
    m.autopilot = f["autopilot"];
    m.base_mode = f["base_mode"];
    m.system_status = f["system_status"];
    m.mavlink_version = f["mavlink_version"];
    return m.Pack();
  }
  if (message == "ATTITUDE") {
    Attitude m;
    m.time_boot_ms = f["time_boot_ms"];
    m.roll = F(f["roll"]);
    m.pitch = F(f["pitch"]);
    m.yaw = F(f["yaw"]);
    m.rollspeed = F(f["rollspeed"]);
    m.pitchspeed = F(f["pitchspeed"]);
    m.yawspeed = F(f["yawspeed"]);
    return m.Pack();
  }
  if (message == "LOCAL_POSITION_NED") {
    LocalPositionNed m;
    m.time_boot_ms = f["time_boot_ms"];
    m.x = F(f["x"]);
    m.y = F(f["y"]);
    m.z = F(f["z"]);
    m.vx = F(f["vx"]);
    m.vy = F(f["vy"]);
    m.vz = F(f["vz"]);
    return m.Pack();
  }
  if (message == "COMMAND_LONG") {
    CommandLong m;
    for (int i = 0; i < 7; ++i) m.param[i] = F(f["param" + std::to_string(i + 1)]);
    m.command = f["command"];
    m.target_system = f["target_system"];
    m.target_component = f["target_component"];
    m.confirmation = f["confirmation"];
    return m.Pack();
  }
  if (message == "COMMAND_ACK") {
    CommandAck m;
    m.command = f["command"];
    m.result = f["result"];
    m.progress = f["progress"];
    m.result_param2 = f["result_param2"];
    m.target_system = f["target_system"];
    m.target_component = f["target_component"];
    return m.Pack();
  }
  if (message == "SET_POSITION_TARGET_LOCAL_NED") {
    SetPositionTargetLocalNed m;
    m.time_boot_ms = f["time_boot_ms"];
    m.x = F(f["x"]);
    m.y = F(f["y"]);
    m.z = F(f["z"]);
    m.vx = F(f["vx"]);
    m.vy = F(f["vy"]);
    m.vz = F(f["vz"]);
    m.afx = F(f["afx"]);
    m.afy = F(f["afy"]);
    m.afz = F(f["afz"]);
    m.yaw = F(f["yaw"]);
    m.yaw_rate = F(f["yaw_rate"]);
    m.type_mask = f["type_mask"];
    m.target_system = f["target_system"];
    m.target_component = f["target_component"];
    m.coordinate_frame = f["coordinate_frame"];
    return m.Pack();
  }
  if (message == "VISION_POSITION_ESTIMATE") {
    VisionPositionEstimate m;
    m.usec = std::stoull(f["usec"].get<std::string>());
    m.x = F(f["x"]);
    m.y = F(f["y"]);
    m.z = F(f["z"]);
    m.roll = F(f["roll"]);
    m.pitch = F(f["pitch"]);
    m.yaw = F(f["yaw"]);
    for (int i = 0; i < 21; ++i) m.covariance[i] = F(f["covariance"][i]);
    m.reset_counter = f["reset_counter"];
    return m.Pack();
  }
  if (message == "HIGHRES_IMU") {
    HighresImu m;
    m.time_usec = std::stoull(f["time_usec"].get<std::string>());
    m.xacc = F(f["xacc"]);
    m.yacc = F(f["yacc"]);
    m.zacc = F(f["zacc"]);
    m.xgyro = F(f["xgyro"]);
    m.ygyro = F(f["ygyro"]);
    m.zgyro = F(f["zgyro"]);
    m.xmag = F(f["xmag"]);
    m.ymag = F(f["ymag"]);
    m.zmag = F(f["zmag"]);
    m.abs_pressure = F(f["abs_pressure"]);
    m.diff_pressure = F(f["diff_pressure"]);
    m.pressure_alt = F(f["pressure_alt"]);
    m.temperature = F(f["temperature"]);
    m.fields_updated = f["fields_updated"];
    m.id = f["id"];
    return m.Pack();
  }
  if (message == "STATUSTEXT") {
    StatusText m;
    m.severity = f["severity"];
    m.text = f["text"];
    m.id = f["id"];
    m.chunk_seq = f["chunk_seq"];
    return m.Pack();
  }
  ADD_FAILURE() << "no packer for " << message;
  return {};
}

TEST(MavlinkCrc, CheckValueOfMcrf4xx) {
  // CRC-16/MCRF4XX of "123456789" is 0x6F91 (the catalogue's check value).
  const std::string s = "123456789";
  EXPECT_EQ(Crc16Mcrf4xx(reinterpret_cast<const uint8_t*>(s.data()), s.size()), 0x6F91);
}

TEST(MavlinkCodec, MessageTableMatchesTheVectors) {
  const json j = LoadVectors();
  ASSERT_GE(j["vectors"].size(), 8u);
  for (const json& v : j["vectors"]) {
    const MessageInfo* info = FindMessage(v["msgid"]);
    ASSERT_NE(info, nullptr) << v["name"];
    EXPECT_EQ(info->name, v["message"].get<std::string>());
    EXPECT_EQ(info->crc_extra, v["crc_extra"].get<int>()) << v["name"];
    EXPECT_EQ(info->max_length, v["payload_length"].get<int>()) << v["name"];
  }
}

TEST(MavlinkCodec, EncodesByteExactlyAsNodeMavlink) {
  const json j = LoadVectors();
  for (const json& v : j["vectors"]) {
    Frame frame;
    frame.seq = v["seq"];
    frame.sysid = v["sysid"];
    frame.compid = v["compid"];
    frame.msgid = v["msgid"];
    frame.payload = PackFromFields(v["message"], v["fields"]);
    EXPECT_EQ(EncodeFrame(frame), FromHex(v["hex"])) << v["name"];
  }
}

TEST(MavlinkCodec, DecodesTheVectorsBackToTheirFields) {
  const json j = LoadVectors();
  Parser parser;
  size_t decoded = 0;
  for (const json& v : j["vectors"]) {
    const std::vector<uint8_t> bytes = FromHex(v["hex"]);
    parser.Feed(bytes);
    Frame frame;
    ASSERT_TRUE(parser.Next(&frame)) << v["name"];
    EXPECT_EQ(frame.msgid, v["msgid"].get<uint32_t>());
    EXPECT_EQ(frame.seq, v["seq"].get<int>());
    EXPECT_EQ(frame.sysid, v["sysid"].get<int>());
    EXPECT_EQ(frame.compid, v["compid"].get<int>());
    EXPECT_EQ(frame.wire_length, bytes[1]);
    // The zero-extended payload equals the full packed payload.
    EXPECT_EQ(frame.payload, PackFromFields(v["message"], v["fields"])) << v["name"];
    ++decoded;
  }
  EXPECT_EQ(decoded, j["vectors"].size());
  EXPECT_EQ(parser.stats().crc_errors, 0u);
  EXPECT_EQ(parser.stats().bytes_skipped, 0u);
}

TEST(MavlinkCodec, TruncatesTrailingZerosButKeepsOneByte) {
  CommandAck ack;  // command 0, result 0, everything zero
  const std::vector<uint8_t> bytes = EncodeFrame(MakeFrame(ack, 0, 1, 1));
  ASSERT_EQ(bytes.size(), kHeaderSize + 1 + kChecksumSize);
  EXPECT_EQ(bytes[1], 1);
  EXPECT_EQ(bytes[kHeaderSize], 0);
  Parser parser;
  parser.Feed(bytes);
  Frame frame;
  ASSERT_TRUE(parser.Next(&frame));
  EXPECT_EQ(frame.payload, std::vector<uint8_t>(10, 0));
}

TEST(MavlinkCodec, MessagesRoundTrip) {
  StatusText st;
  st.severity = 3;
  st.text = "Offboard lost";
  st.id = 7;
  StatusText back = StatusText::Unpack(st.Pack());
  EXPECT_EQ(back.severity, 3);
  EXPECT_EQ(back.text, "Offboard lost");
  EXPECT_EQ(back.id, 7);
  st.text = std::string(60, 'x');  // longer than the field: cut to 50
  EXPECT_EQ(StatusText::Unpack(st.Pack()).text, std::string(50, 'x'));

  VisionPositionEstimate vpe;
  vpe.usec = 0x0123456789ABCDEFull;
  vpe.x = 1.5f;
  vpe.yaw = -2.0f;
  vpe.covariance[20] = 0.25f;
  vpe.reset_counter = 9;
  const VisionPositionEstimate v2 = VisionPositionEstimate::Unpack(vpe.Pack());
  EXPECT_EQ(v2.usec, vpe.usec);
  EXPECT_EQ(v2.x, 1.5f);
  EXPECT_EQ(v2.yaw, -2.0f);
  EXPECT_EQ(v2.covariance[20], 0.25f);
  EXPECT_EQ(v2.reset_counter, 9);
  // An old sender without the extension fields: they read as zero.
  std::vector<uint8_t> base = vpe.Pack();
  base.resize(32);
  const VisionPositionEstimate v3 = VisionPositionEstimate::Unpack(base);
  EXPECT_EQ(v3.covariance[20], 0.0f);
  EXPECT_EQ(v3.reset_counter, 0);
}

// HIGHRES_IMU's wire layout written out from common.xml by hand (uint64
// first, then the 13 floats in definition order, the uint16 bitmap, the
// uint8 extension): every field at its offset, little endian.
TEST(MavlinkCodec, HighresImuLayoutFromTheSpecification) {
  HighresImu m;
  m.time_usec = 0x0102030405060708ull;
  float* floats[] = {&m.xacc,          &m.yacc,         &m.zacc,       &m.xgyro, &m.ygyro,
                     &m.zgyro,         &m.xmag,         &m.ymag,       &m.zmag,  &m.abs_pressure,
                     &m.diff_pressure, &m.pressure_alt, &m.temperature};
  // 2^k, k = 1..13: the float's bit pattern is (127 + k) << 23.
  for (int k = 0; k < 13; ++k) *floats[k] = std::ldexp(1.0f, k + 1);
  m.fields_updated = 0xBEEF;
  m.id = 0x5A;
  const std::vector<uint8_t> p = m.Pack();
  ASSERT_EQ(p.size(), 63u);
  for (int i = 0; i < 8; ++i) EXPECT_EQ(p[i], 8 - i) << "time_usec byte " << i;
  for (int k = 0; k < 13; ++k) {
    const uint32_t bits = static_cast<uint32_t>(127 + k + 1) << 23;
    const size_t at = 8 + 4 * static_cast<size_t>(k);
    const uint32_t wire =
        p[at] | (p[at + 1] << 8) | (p[at + 2] << 16) | (static_cast<uint32_t>(p[at + 3]) << 24);
    EXPECT_EQ(wire, bits) << "float field " << k;
  }
  EXPECT_EQ(p[60], 0xEF);
  EXPECT_EQ(p[61], 0xBE);
  EXPECT_EQ(p[62], 0x5A);
  const HighresImu back = HighresImu::Unpack(p);
  EXPECT_EQ(back.time_usec, m.time_usec);
  EXPECT_EQ(back.zacc, 8.0f);
  EXPECT_EQ(back.temperature, 8192.0f);
  EXPECT_EQ(back.id, 0x5A);
  // A sender without the extension (62 bytes): the id reads as 0.
  std::vector<uint8_t> base = p;
  base.resize(62);
  EXPECT_EQ(HighresImu::Unpack(base).id, 0);
  EXPECT_EQ(HighresImu::Unpack(base).fields_updated, 0xBEEF);
}

std::vector<uint8_t> SampleStream() {
  Heartbeat hb;
  hb.custom_mode = 0x00060000;
  hb.type = kMavTypeQuadrotor;
  hb.autopilot = kMavAutopilotPx4;
  LocalPositionNed lp;
  lp.x = 1.0f;
  lp.z = -2.0f;
  std::vector<uint8_t> a = EncodeFrame(MakeFrame(hb, 1, 1, 1));
  const std::vector<uint8_t> b = EncodeFrame(MakeFrame(lp, 2, 1, 1));
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

TEST(MavlinkParser, SkipsGarbageAndFalseStartBytes) {
  std::vector<uint8_t> stream = {0x00, 0x13, kStx, 0x05, 0xFD, 0xFD, 0x42};
  const std::vector<uint8_t> good = SampleStream();
  stream.insert(stream.end(), good.begin(), good.end());
  stream.push_back(0x77);
  Parser parser;
  parser.Feed(stream);
  Frame frame;
  ASSERT_TRUE(parser.Next(&frame));
  EXPECT_EQ(frame.msgid, Heartbeat::kId);
  EXPECT_EQ(Heartbeat::Unpack(frame.payload).custom_mode, 0x00060000u);
  ASSERT_TRUE(parser.Next(&frame));
  EXPECT_EQ(frame.msgid, LocalPositionNed::kId);
  EXPECT_EQ(LocalPositionNed::Unpack(frame.payload).z, -2.0f);
  EXPECT_FALSE(parser.Next(&frame));
  EXPECT_EQ(parser.stats().frames, 2u);
  EXPECT_GE(parser.stats().bytes_skipped, 7u);
}

TEST(MavlinkParser, WaitsForTruncatedFramesAndCompletesThem) {
  const std::vector<uint8_t> stream = SampleStream();
  Parser parser;
  Frame frame;
  size_t got = 0;
  for (uint8_t byte : stream) {  // one byte at a time
    parser.Feed(&byte, 1);
    while (parser.Next(&frame)) ++got;
  }
  EXPECT_EQ(got, 2u);
  EXPECT_EQ(parser.stats().crc_errors, 0u);
}

TEST(MavlinkParser, RejectsEveryCorruptedByte) {
  const std::vector<uint8_t> good = EncodeFrame(MakeFrame(LocalPositionNed{}, 9, 1, 1));
  // Flip one bit in each byte after the start byte: the frame must never be
  // accepted as it is (the CRC covers len..payload and the CRC itself).
  for (size_t i = 1; i < good.size(); ++i) {
    std::vector<uint8_t> bad = good;
    bad[i] ^= 0x10;
    Parser parser;
    parser.Feed(bad);
    Frame frame;
    bool accepted_original = false;
    while (parser.Next(&frame)) {
      if (frame.msgid == LocalPositionNed::kId && frame.seq == 9) accepted_original = true;
    }
    EXPECT_FALSE(accepted_original) << "byte " << i;
  }
}

TEST(MavlinkParser, SkipsSignedFramesSignature) {
  std::vector<uint8_t> frame_bytes = EncodeFrame(MakeFrame(Heartbeat{}, 3, 1, 1));
  // Mark as signed: the flag is part of the checksummed header, so recompute.
  frame_bytes[2] = kIncompatSigned;
  const size_t n = frame_bytes.size();
  uint16_t crc = Crc16Mcrf4xx(frame_bytes.data() + 1, n - 3);
  crc = CrcAccumulate(FindMessage(0)->crc_extra, crc);
  frame_bytes[n - 2] = crc & 0xFF;
  frame_bytes[n - 1] = crc >> 8;
  frame_bytes.insert(frame_bytes.end(), kSignatureSize, 0xAB);
  const std::vector<uint8_t> next = EncodeFrame(MakeFrame(LocalPositionNed{}, 4, 1, 1));
  frame_bytes.insert(frame_bytes.end(), next.begin(), next.end());
  Parser parser;
  parser.Feed(frame_bytes);
  Frame frame;
  ASSERT_TRUE(parser.Next(&frame));
  EXPECT_EQ(frame.seq, 3);
  ASSERT_TRUE(parser.Next(&frame));
  EXPECT_EQ(frame.seq, 4);
  EXPECT_EQ(parser.stats().bytes_skipped, 0u);
}

// Regenerates the vectors with node-mavlink, when it is installed, and
// checks the committed file is what it prints.
TEST(MavlinkVectors, GeneratorReproducesTheCommittedFile) {
  const char* env = std::getenv("AMLOC_NODE_MAVLINK_PREFIX");
  // scripts/setup.sh installs it under the source tree's build/npm.
  const std::string prefix =
      env != nullptr ? env : std::string(AMLOC_SOURCE_DIR) + "/build/npm";
  if (std::system("node --version > /dev/null 2>&1") != 0) {
    GTEST_SKIP() << "node is not installed; vectors not regenerated";
  }
  std::ifstream probe(prefix + "/node_modules/node-mavlink/package.json");
  if (!probe.good()) {
    GTEST_SKIP() << "node-mavlink not installed under " << prefix << " (npm install --prefix "
                 << prefix << " node-mavlink)";
  }
  const std::string cmd =
      "node " + std::string(AMLOC_SOURCE_DIR) + "/tests/online/mavlink_vectors.mjs " + prefix;
  FILE* pipe = popen(cmd.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::string output;
  char buffer[4096];
  size_t n;
  while ((n = fread(buffer, 1, sizeof(buffer), pipe)) > 0) output.append(buffer, n);
  ASSERT_EQ(pclose(pipe), 0) << cmd;
  EXPECT_EQ(json::parse(output)["vectors"], LoadVectors()["vectors"]);
}

}  // namespace
}  // namespace amloc::online::mavlink
