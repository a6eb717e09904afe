#include "amloc/online/mavlink_codec.h"

#include <algorithm>
#include <cstring>

#include "amloc/core/error.h"

namespace amloc::online::mavlink {
namespace {

constexpr MessageInfo kMessages[] = {
    {0, "HEARTBEAT", 50, 9, 9},
    {30, "ATTITUDE", 39, 28, 28},
    {32, "LOCAL_POSITION_NED", 185, 28, 28},
    {76, "COMMAND_LONG", 152, 33, 33},
    {77, "COMMAND_ACK", 143, 3, 10},
    {84, "SET_POSITION_TARGET_LOCAL_NED", 143, 53, 53},
    {102, "VISION_POSITION_ESTIMATE", 158, 32, 117},
    {105, "HIGHRES_IMU", 93, 62, 63},
    {253, "STATUSTEXT", 83, 51, 54},
};

// Little-endian writer / reader over a payload buffer (explicit byte order,
// independent of the host's).
class Writer {
 public:
  explicit Writer(size_t size) : bytes_(size, 0) {}
  Writer& U8(uint8_t v) {
    bytes_.at(pos_++) = v;
    return *this;
  }
  Writer& U16(uint16_t v) { return U8(v & 0xFF).U8(v >> 8); }
  Writer& U32(uint32_t v) { return U16(v & 0xFFFF).U16(v >> 16); }
  Writer& U64(uint64_t v) {
    return U32(static_cast<uint32_t>(v)).U32(static_cast<uint32_t>(v >> 32));
  }
  Writer& I32(int32_t v) { return U32(static_cast<uint32_t>(v)); }
  Writer& F32(float v) {
    uint32_t bits;
    std::memcpy(&bits, &v, 4);
    return U32(bits);
  }
  std::vector<uint8_t> Done() {
    THROW_IF_SHORT();
    return std::move(bytes_);
  }

 private:
  void THROW_IF_SHORT() const {
    if (pos_ != bytes_.size())
      throw InternalError("mavlink: payload layout does not fill the message");
  }
  std::vector<uint8_t> bytes_;
  size_t pos_ = 0;
};

class Reader {
 public:
  Reader(const std::vector<uint8_t>& payload, size_t size) : bytes_(payload) {
    bytes_.resize(std::max(size, bytes_.size()), 0);  // zero-extend truncated payloads
  }
  uint8_t U8() { return bytes_.at(pos_++); }
  uint16_t U16() {
    const uint16_t lo = U8();
    return static_cast<uint16_t>(lo | (static_cast<uint16_t>(U8()) << 8));
  }
  uint32_t U32() {
    const uint32_t lo = U16();
    return lo | (static_cast<uint32_t>(U16()) << 16);
  }
  uint64_t U64() {
    const uint64_t lo = U32();
    return lo | (static_cast<uint64_t>(U32()) << 32);
  }
  int32_t I32() { return static_cast<int32_t>(U32()); }
  float F32() {
    const uint32_t bits = U32();
    float v;
    std::memcpy(&v, &bits, 4);
    return v;
  }

 private:
  std::vector<uint8_t> bytes_;
  size_t pos_ = 0;
};

}  // namespace

uint16_t CrcAccumulate(uint8_t byte, uint16_t crc) {
  uint8_t tmp = byte ^ static_cast<uint8_t>(crc & 0xFF);
  tmp ^= static_cast<uint8_t>(tmp << 4);
  return static_cast<uint16_t>((crc >> 8) ^ (static_cast<uint16_t>(tmp) << 8) ^
                               (static_cast<uint16_t>(tmp) << 3) ^ (tmp >> 4));
}

uint16_t Crc16Mcrf4xx(const uint8_t* data, size_t size, uint16_t crc) {
  for (size_t i = 0; i < size; ++i) crc = CrcAccumulate(data[i], crc);
  return crc;
}

const MessageInfo* FindMessage(uint32_t msgid) {
  for (const MessageInfo& m : kMessages) {
    if (m.id == msgid) return &m;
  }
  return nullptr;
}

std::string MavResultName(uint8_t result) {
  switch (result) {
    case kMavResultAccepted:
      return "ACCEPTED";
    case kMavResultTemporarilyRejected:
      return "TEMPORARILY_REJECTED";
    case kMavResultDenied:
      return "DENIED";
    case kMavResultUnsupported:
      return "UNSUPPORTED";
    case kMavResultFailed:
      return "FAILED";
    case kMavResultInProgress:
      return "IN_PROGRESS";
    default:
      return "RESULT_" + std::to_string(result);
  }
}

std::vector<uint8_t> EncodeFrame(const Frame& frame) {
  const MessageInfo* info = FindMessage(frame.msgid);
  if (info == nullptr) {
    throw InternalError("mavlink: cannot encode unknown message id " + std::to_string(frame.msgid));
  }
  if (frame.payload.size() > info->max_length) {
    throw InternalError(std::string("mavlink: payload of ") + info->name + " too long");
  }
  size_t length = frame.payload.size();
  while (length > 1 && frame.payload[length - 1] == 0) --length;  // keep >= 1 byte
  std::vector<uint8_t> out;
  out.reserve(kHeaderSize + length + kChecksumSize);
  out.push_back(kStx);
  out.push_back(static_cast<uint8_t>(length));
  out.push_back(frame.incompat_flags & static_cast<uint8_t>(~kIncompatSigned));
  out.push_back(frame.compat_flags);
  out.push_back(frame.seq);
  out.push_back(frame.sysid);
  out.push_back(frame.compid);
  out.push_back(static_cast<uint8_t>(frame.msgid & 0xFF));
  out.push_back(static_cast<uint8_t>((frame.msgid >> 8) & 0xFF));
  out.push_back(static_cast<uint8_t>((frame.msgid >> 16) & 0xFF));
  out.insert(out.end(), frame.payload.begin(), frame.payload.begin() + static_cast<long>(length));
  uint16_t crc = Crc16Mcrf4xx(out.data() + 1, out.size() - 1);
  crc = CrcAccumulate(info->crc_extra, crc);
  out.push_back(static_cast<uint8_t>(crc & 0xFF));
  out.push_back(static_cast<uint8_t>(crc >> 8));
  return out;
}

void Parser::Feed(const uint8_t* data, size_t size) {
  buffer_.insert(buffer_.end(), data, data + size);
}

bool Parser::Next(Frame* frame) {
  size_t start = 0;
  auto drop = [&](size_t n) { start += n; };
  bool found = false;
  while (true) {
    // Resynchronise on the start byte.
    size_t stx = start;
    while (stx < buffer_.size() && buffer_[stx] != kStx) ++stx;
    stats_.bytes_skipped += stx - start;
    start = stx;
    if (buffer_.size() - start < kHeaderSize) break;  // wait for a header
    const uint8_t* h = buffer_.data() + start;
    const uint8_t length = h[1];
    const uint8_t incompat = h[2];
    const uint32_t msgid =
        h[7] | (static_cast<uint32_t>(h[8]) << 8) | (static_cast<uint32_t>(h[9]) << 16);
    const MessageInfo* info = FindMessage(msgid);
    if ((incompat & ~kIncompatSigned) != 0 || info == nullptr || length > info->max_length) {
      // Unknown incompatibility flag or id (or an impossible length): we
      // cannot check this frame; drop its start byte and look further.
      if (info == nullptr) ++stats_.unknown_ids;
      ++stats_.bytes_skipped;
      drop(1);
      continue;
    }
    const size_t total = kHeaderSize + length + kChecksumSize +
                         ((incompat & kIncompatSigned) != 0 ? kSignatureSize : 0);
    if (buffer_.size() - start < total) break;  // truncated so far: wait
    uint16_t crc = Crc16Mcrf4xx(h + 1, kHeaderSize - 1 + length);
    crc = CrcAccumulate(info->crc_extra, crc);
    const uint16_t wire_crc =
        static_cast<uint16_t>(h[kHeaderSize + length] | (h[kHeaderSize + length + 1] << 8));
    if (crc != wire_crc) {
      ++stats_.crc_errors;
      ++stats_.bytes_skipped;
      drop(1);
      continue;
    }
    frame->wire_length = length;
    frame->incompat_flags = incompat;
    frame->compat_flags = h[3];
    frame->seq = h[4];
    frame->sysid = h[5];
    frame->compid = h[6];
    frame->msgid = msgid;
    frame->payload.assign(h + kHeaderSize, h + kHeaderSize + length);
    frame->payload.resize(info->max_length, 0);
    ++stats_.frames;
    drop(total);
    found = true;
    break;
  }
  buffer_.erase(buffer_.begin(),
                buffer_.begin() + static_cast<long>(std::min(start, buffer_.size())));
  return found;
}

// ---- messages -------------------------------------------------------------

std::vector<uint8_t> Heartbeat::Pack() const {
  return Writer(9)
      .U32(custom_mode)
      .U8(type)
      .U8(autopilot)
      .U8(base_mode)
      .U8(system_status)
      .U8(mavlink_version)
      .Done();
}
Heartbeat Heartbeat::Unpack(const std::vector<uint8_t>& payload) {
  Reader r(payload, 9);
  Heartbeat m;
  m.custom_mode = r.U32();
  m.type = r.U8();
  m.autopilot = r.U8();
  m.base_mode = r.U8();
  m.system_status = r.U8();
  m.mavlink_version = r.U8();
  return m;
}

std::vector<uint8_t> Attitude::Pack() const {
  return Writer(28)
      .U32(time_boot_ms)
      .F32(roll)
      .F32(pitch)
      .F32(yaw)
      .F32(rollspeed)
      .F32(pitchspeed)
      .F32(yawspeed)
      .Done();
}
Attitude Attitude::Unpack(const std::vector<uint8_t>& payload) {
  Reader r(payload, 28);
  Attitude m;
  m.time_boot_ms = r.U32();
  m.roll = r.F32();
  m.pitch = r.F32();
  m.yaw = r.F32();
  m.rollspeed = r.F32();
  m.pitchspeed = r.F32();
  m.yawspeed = r.F32();
  return m;
}

std::vector<uint8_t> LocalPositionNed::Pack() const {
  return Writer(28).U32(time_boot_ms).F32(x).F32(y).F32(z).F32(vx).F32(vy).F32(vz).Done();
}
LocalPositionNed LocalPositionNed::Unpack(const std::vector<uint8_t>& payload) {
  Reader r(payload, 28);
  LocalPositionNed m;
  m.time_boot_ms = r.U32();
  m.x = r.F32();
  m.y = r.F32();
  m.z = r.F32();
  m.vx = r.F32();
  m.vy = r.F32();
  m.vz = r.F32();
  return m;
}

std::vector<uint8_t> CommandLong::Pack() const {
  Writer w(33);
  for (float p : param) w.F32(p);
  return w.U16(command).U8(target_system).U8(target_component).U8(confirmation).Done();
}
CommandLong CommandLong::Unpack(const std::vector<uint8_t>& payload) {
  Reader r(payload, 33);
  CommandLong m;
  for (float& p : m.param) p = r.F32();
  m.command = r.U16();
  m.target_system = r.U8();
  m.target_component = r.U8();
  m.confirmation = r.U8();
  return m;
}

std::vector<uint8_t> CommandAck::Pack() const {
  return Writer(10)
      .U16(command)
      .U8(result)
      .U8(progress)
      .I32(result_param2)
      .U8(target_system)
      .U8(target_component)
      .Done();
}
CommandAck CommandAck::Unpack(const std::vector<uint8_t>& payload) {
  Reader r(payload, 10);
  CommandAck m;
  m.command = r.U16();
  m.result = r.U8();
  m.progress = r.U8();
  m.result_param2 = r.I32();
  m.target_system = r.U8();
  m.target_component = r.U8();
  return m;
}

std::vector<uint8_t> SetPositionTargetLocalNed::Pack() const {
  return Writer(53)
      .U32(time_boot_ms)
      .F32(x)
      .F32(y)
      .F32(z)
      .F32(vx)
      .F32(vy)
      .F32(vz)
      .F32(afx)
      .F32(afy)
      .F32(afz)
      .F32(yaw)
      .F32(yaw_rate)
      .U16(type_mask)
      .U8(target_system)
      .U8(target_component)
      .U8(coordinate_frame)
      .Done();
}
SetPositionTargetLocalNed SetPositionTargetLocalNed::Unpack(const std::vector<uint8_t>& payload) {
  Reader r(payload, 53);
  SetPositionTargetLocalNed m;
  m.time_boot_ms = r.U32();
  m.x = r.F32();
  m.y = r.F32();
  m.z = r.F32();
  m.vx = r.F32();
  m.vy = r.F32();
  m.vz = r.F32();
  m.afx = r.F32();
  m.afy = r.F32();
  m.afz = r.F32();
  m.yaw = r.F32();
  m.yaw_rate = r.F32();
  m.type_mask = r.U16();
  m.target_system = r.U8();
  m.target_component = r.U8();
  m.coordinate_frame = r.U8();
  return m;
}

std::vector<uint8_t> VisionPositionEstimate::Pack() const {
  Writer w(117);
  w.U64(usec).F32(x).F32(y).F32(z).F32(roll).F32(pitch).F32(yaw);
  for (float c : covariance) w.F32(c);
  return w.U8(reset_counter).Done();
}
VisionPositionEstimate VisionPositionEstimate::Unpack(const std::vector<uint8_t>& payload) {
  Reader r(payload, 117);
  VisionPositionEstimate m;
  m.usec = r.U64();
  m.x = r.F32();
  m.y = r.F32();
  m.z = r.F32();
  m.roll = r.F32();
  m.pitch = r.F32();
  m.yaw = r.F32();
  for (float& c : m.covariance) c = r.F32();
  m.reset_counter = r.U8();
  return m;
}

std::vector<uint8_t> HighresImu::Pack() const {
  return Writer(63)
      .U64(time_usec)
      .F32(xacc)
      .F32(yacc)
      .F32(zacc)
      .F32(xgyro)
      .F32(ygyro)
      .F32(zgyro)
      .F32(xmag)
      .F32(ymag)
      .F32(zmag)
      .F32(abs_pressure)
      .F32(diff_pressure)
      .F32(pressure_alt)
      .F32(temperature)
      .U16(fields_updated)
      .U8(id)
      .Done();
}
HighresImu HighresImu::Unpack(const std::vector<uint8_t>& payload) {
  Reader r(payload, 63);
  HighresImu m;
  m.time_usec = r.U64();
  m.xacc = r.F32();
  m.yacc = r.F32();
  m.zacc = r.F32();
  m.xgyro = r.F32();
  m.ygyro = r.F32();
  m.zgyro = r.F32();
  m.xmag = r.F32();
  m.ymag = r.F32();
  m.zmag = r.F32();
  m.abs_pressure = r.F32();
  m.diff_pressure = r.F32();
  m.pressure_alt = r.F32();
  m.temperature = r.F32();
  m.fields_updated = r.U16();
  m.id = r.U8();
  return m;
}

std::vector<uint8_t> StatusText::Pack() const {
  Writer w(54);
  w.U8(severity);
  for (size_t i = 0; i < 50; ++i) w.U8(i < text.size() ? static_cast<uint8_t>(text[i]) : 0);
  return w.U16(id).U8(chunk_seq).Done();
}
StatusText StatusText::Unpack(const std::vector<uint8_t>& payload) {
  Reader r(payload, 54);
  StatusText m;
  m.severity = r.U8();
  m.text.clear();
  bool ended = false;
  for (size_t i = 0; i < 50; ++i) {
    const uint8_t c = r.U8();
    if (c == 0) ended = true;
    if (!ended) m.text.push_back(static_cast<char>(c));
  }
  m.id = r.U16();
  m.chunk_seq = r.U8();
  return m;
}

}  // namespace amloc::online::mavlink
