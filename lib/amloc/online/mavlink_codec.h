// A small MAVLink v2 codec of our own (Debian has no MAVLink package), for
// the messages the MAVLink link and the fake autopilot exchange.
//
// Frame (v2, unsigned):
//   0xFD, len, incompat_flags, compat_flags, seq, sysid, compid,
//   msgid (24 bit little endian), payload[len], crc (16 bit little endian)
// with the payload's trailing zero bytes truncated on send (at least one
// byte kept, as the specification asks) and zero-extended on receive. The
// checksum is CRC-16/MCRF4XX (poly 0x1021 reflected, init 0xFFFF, the
// "X.25" checksum of the MAVLink sources) over len..payload, followed by the
// message's CRC_EXTRA byte (a hash of its definition). Signed frames
// (incompat flag 0x01) carry 13 more bytes; the parser skips the signature
// without checking it. All multi-byte fields are little endian; the fields
// are in the wire order the specification gives (sorted by type size, base
// fields first, extension fields after them in definition order).
//
// Messages (id, CRC_EXTRA, base/with-extensions payload length):
//   HEARTBEAT                       0   50   9 / 9
//   ATTITUDE                       30   39  28 / 28
//   LOCAL_POSITION_NED             32  185  28 / 28
//   COMMAND_LONG                   76  152  33 / 33
//   COMMAND_ACK                    77  143   3 / 10
//   SET_POSITION_TARGET_LOCAL_NED  84  143  53 / 53
//   VISION_POSITION_ESTIMATE      102  158  32 / 117
//   HIGHRES_IMU                   105   93  62 / 63
//   STATUSTEXT                    253   83  51 / 54
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace amloc::online::mavlink {

constexpr uint8_t kStx = 0xFD;
constexpr size_t kHeaderSize = 10;  // STX .. msgid
constexpr size_t kChecksumSize = 2;
constexpr size_t kSignatureSize = 13;
constexpr uint8_t kIncompatSigned = 0x01;

// CRC-16/MCRF4XX accumulation of bytes onto crc (start with 0xFFFF).
uint16_t CrcAccumulate(uint8_t byte, uint16_t crc);
uint16_t Crc16Mcrf4xx(const uint8_t* data, size_t size, uint16_t crc = 0xFFFF);

struct MessageInfo {
  uint32_t id;
  const char* name;
  uint8_t crc_extra;
  uint8_t base_length;  // payload bytes without extension fields
  uint8_t max_length;   // with extension fields
};
// nullptr for a message id this codec does not know.
const MessageInfo* FindMessage(uint32_t msgid);

struct Frame {
  uint8_t incompat_flags = 0;
  uint8_t compat_flags = 0;
  uint8_t seq = 0;
  uint8_t sysid = 0;
  uint8_t compid = 0;
  uint32_t msgid = 0;
  // On encode: the full (untruncated) payload. On decode: the payload
  // zero-extended to the message's max_length.
  std::vector<uint8_t> payload;
  uint8_t wire_length = 0;  // decode: the len byte as received
};

// Encodes a frame of a known message (throws InternalError for an unknown
// id or a payload longer than the message's max_length). Never signs.
std::vector<uint8_t> EncodeFrame(const Frame& frame);

// Incremental parser: feed bytes (datagrams or a stream), take out frames.
// Garbage is skipped byte by byte until a start byte with a valid header and
// checksum; a frame whose checksum fails or whose id is unknown costs only
// its start byte (so a real frame hidden behind a false start is found);
// a truncated frame waits for more bytes.
class Parser {
 public:
  struct Stats {
    uint64_t frames = 0;         // good frames returned
    uint64_t crc_errors = 0;     // known id, checksum mismatch
    uint64_t unknown_ids = 0;    // start byte + header with an id we do not know
    uint64_t bytes_skipped = 0;  // bytes dropped while resynchronising
  };
  void Feed(const uint8_t* data, size_t size);
  void Feed(const std::vector<uint8_t>& data) { Feed(data.data(), data.size()); }
  // Next complete, checked frame; false when none is buffered.
  bool Next(Frame* frame);
  // Drops a partial frame (call between datagrams if frames never span them).
  void Reset() { buffer_.clear(); }
  const Stats& stats() const { return stats_; }

 private:
  std::vector<uint8_t> buffer_;
  Stats stats_;
};

// ---- messages -------------------------------------------------------------

// MAV_TYPE / MAV_AUTOPILOT / MAV_MODE_FLAG / MAV_STATE / MAV_CMD / MAV_RESULT
// / MAV_FRAME / MAV_SEVERITY values used here (common.xml, minimal.xml).
enum : uint8_t {
  kMavTypeQuadrotor = 2,
  kMavTypeGcs = 6,
  kMavTypeOnboardController = 18,
  kMavAutopilotGeneric = 0,
  kMavAutopilotArdupilotMega = 3,
  kMavAutopilotInvalid = 8,
  kMavAutopilotPx4 = 12,
  kMavModeFlagCustomModeEnabled = 1,
  kMavModeFlagGuidedEnabled = 8,
  kMavModeFlagSafetyArmed = 128,
  kMavStateStandby = 3,
  kMavStateActive = 4,
  kMavFrameLocalNed = 1,
  kMavFrameBodyNed = 8,
  kMavFrameBodyOffsetNed = 9,
};
enum : uint16_t {
  kMavCmdNavLand = 21,
  kMavCmdNavTakeoff = 22,
  kMavCmdDoSetMode = 176,
  kMavCmdComponentArmDisarm = 400,
  kMavCmdSetMessageInterval = 511,  // param1 message id, param2 interval (us; -1 off, 0 default)
};
enum : uint8_t {
  kMavResultAccepted = 0,
  kMavResultTemporarilyRejected = 1,
  kMavResultDenied = 2,
  kMavResultUnsupported = 3,
  kMavResultFailed = 4,
  kMavResultInProgress = 5,
};
// POSITION_TARGET_TYPEMASK bits: a set bit means "ignore this field".
enum : uint16_t {
  kIgnorePosition = 1 | 2 | 4,
  kIgnoreVelocity = 8 | 16 | 32,
  kIgnoreAcceleration = 64 | 128 | 256,
  kIgnoreYaw = 1024,
  kIgnoreYawRate = 2048,
};
std::string MavResultName(uint8_t result);

struct Heartbeat {
  static constexpr uint32_t kId = 0;
  uint32_t custom_mode = 0;
  uint8_t type = 0;
  uint8_t autopilot = 0;
  uint8_t base_mode = 0;
  uint8_t system_status = 0;
  uint8_t mavlink_version = 3;
  std::vector<uint8_t> Pack() const;
  static Heartbeat Unpack(const std::vector<uint8_t>& payload);
};

struct Attitude {
  static constexpr uint32_t kId = 30;
  uint32_t time_boot_ms = 0;
  float roll = 0, pitch = 0, yaw = 0;                 // rad, FRD body in NED
  float rollspeed = 0, pitchspeed = 0, yawspeed = 0;  // rad/s
  std::vector<uint8_t> Pack() const;
  static Attitude Unpack(const std::vector<uint8_t>& payload);
};

struct LocalPositionNed {
  static constexpr uint32_t kId = 32;
  uint32_t time_boot_ms = 0;
  float x = 0, y = 0, z = 0;     // m, local NED
  float vx = 0, vy = 0, vz = 0;  // m/s, local NED
  std::vector<uint8_t> Pack() const;
  static LocalPositionNed Unpack(const std::vector<uint8_t>& payload);
};

struct CommandLong {
  static constexpr uint32_t kId = 76;
  std::array<float, 7> param{};  // param1..param7
  uint16_t command = 0;
  uint8_t target_system = 0;
  uint8_t target_component = 0;
  uint8_t confirmation = 0;
  std::vector<uint8_t> Pack() const;
  static CommandLong Unpack(const std::vector<uint8_t>& payload);
};

struct CommandAck {
  static constexpr uint32_t kId = 77;
  uint16_t command = 0;
  uint8_t result = 0;
  // extensions
  uint8_t progress = 0;
  int32_t result_param2 = 0;
  uint8_t target_system = 0;
  uint8_t target_component = 0;
  std::vector<uint8_t> Pack() const;
  static CommandAck Unpack(const std::vector<uint8_t>& payload);
};

struct SetPositionTargetLocalNed {
  static constexpr uint32_t kId = 84;
  uint32_t time_boot_ms = 0;
  float x = 0, y = 0, z = 0;
  float vx = 0, vy = 0, vz = 0;
  float afx = 0, afy = 0, afz = 0;
  float yaw = 0, yaw_rate = 0;
  uint16_t type_mask = 0;
  uint8_t target_system = 0;
  uint8_t target_component = 0;
  uint8_t coordinate_frame = 0;
  std::vector<uint8_t> Pack() const;
  static SetPositionTargetLocalNed Unpack(const std::vector<uint8_t>& payload);
};

struct VisionPositionEstimate {
  static constexpr uint32_t kId = 102;
  uint64_t usec = 0;
  float x = 0, y = 0, z = 0;           // m, local NED
  float roll = 0, pitch = 0, yaw = 0;  // rad
  // extensions
  std::array<float, 21> covariance{};  // upper triangle row-major; NaN first: unknown
  uint8_t reset_counter = 0;
  std::vector<uint8_t> Pack() const;
  static VisionPositionEstimate Unpack(const std::vector<uint8_t>& payload);
};

// Raw IMU at high resolution (PX4 streams it on the onboard link): SI units,
// body FRD axes (x forward, y right, z down).
struct HighresImu {
  static constexpr uint32_t kId = 105;
  uint64_t time_usec = 0;
  float xacc = 0, yacc = 0, zacc = 0;         // m/s^2, specific force (at rest z = -g)
  float xgyro = 0, ygyro = 0, zgyro = 0;      // rad/s
  float xmag = 0, ymag = 0, zmag = 0;         // gauss
  float abs_pressure = 0, diff_pressure = 0;  // hPa
  float pressure_alt = 0;                     // m
  float temperature = 0;                      // degC
  uint16_t fields_updated = 0;                // HIGHRES_IMU_UPDATED_FLAGS bitmap
  // extensions
  uint8_t id = 0;  // IMU instance
  std::vector<uint8_t> Pack() const;
  static HighresImu Unpack(const std::vector<uint8_t>& payload);
};
// HIGHRES_IMU_UPDATED_FLAGS bits used here.
enum : uint16_t {
  kHighresImuUpdatedAcc = 0x07,   // XACC | YACC | ZACC
  kHighresImuUpdatedGyro = 0x38,  // XGYRO | YGYRO | ZGYRO
};

struct StatusText {
  static constexpr uint32_t kId = 253;
  uint8_t severity = 6;  // MAV_SEVERITY_INFO
  std::string text;      // up to 50 characters (longer is cut)
  // extensions
  uint16_t id = 0;
  uint8_t chunk_seq = 0;
  std::vector<uint8_t> Pack() const;
  static StatusText Unpack(const std::vector<uint8_t>& payload);
};

// Frame of a message with the given header fields.
template <typename Message>
Frame MakeFrame(const Message& message, uint8_t seq, uint8_t sysid, uint8_t compid) {
  Frame f;
  f.seq = seq;
  f.sysid = sysid;
  f.compid = compid;
  f.msgid = Message::kId;
  f.payload = message.Pack();
  return f;
}

}  // namespace amloc::online::mavlink
