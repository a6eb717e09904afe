// libFuzzer harness: the MAVLink v2 parser and message decoders
// (online/mavlink_codec.h), which read whatever arrives on the MAVLink link's
// UDP port.
//
// The input is fed to a Parser in chunks whose sizes come from the input's
// first byte (so frames span Feed calls). Every frame the parser returns must
// be of a known id, carry the message's max_length payload, and decode; a
// decoded message packed, framed and parsed again must give the same payload
// (for STATUSTEXT, up to the text's terminating NUL).
// Any exception, any sanitizer report and a violated property are failures.
#include <algorithm>
#include <cstdint>
#include <vector>

#include "amloc/online/mavlink_codec.h"
#include "fuzz_common.h"

namespace mav = amloc::online::mavlink;

namespace {

template <typename Message>
std::vector<uint8_t> Repack(const std::vector<uint8_t>& payload) {
  return Message::Unpack(payload).Pack();
}

std::vector<uint8_t> RepackById(uint32_t id, const std::vector<uint8_t>& payload) {
  switch (id) {
    case mav::Heartbeat::kId: return Repack<mav::Heartbeat>(payload);
    case mav::Attitude::kId: return Repack<mav::Attitude>(payload);
    case mav::LocalPositionNed::kId: return Repack<mav::LocalPositionNed>(payload);
    case mav::CommandLong::kId: return Repack<mav::CommandLong>(payload);
    case mav::CommandAck::kId: return Repack<mav::CommandAck>(payload);
    case mav::SetPositionTargetLocalNed::kId: return Repack<mav::SetPositionTargetLocalNed>(payload);
    case mav::VisionPositionEstimate::kId: return Repack<mav::VisionPositionEstimate>(payload);
    case mav::HighresImu::kId: return Repack<mav::HighresImu>(payload);
    case mav::StatusText::kId: return Repack<mav::StatusText>(payload);
    default: FUZZ_ASSERT(false, "the parser returned a frame of an unknown id");
  }
  return {};
}

// STATUSTEXT's text (bytes 1-50) ends at its first NUL (the specification);
// what follows the NUL is not part of the message.
std::vector<uint8_t> Canonical(uint32_t id, std::vector<uint8_t> p) {
  if (id != mav::StatusText::kId) return p;
  bool ended = false;
  for (size_t i = 1; i <= 50 && i < p.size(); ++i) {
    if (p[i] == 0) ended = true;
    if (ended) p[i] = 0;
  }
  return p;
}

// The payload zero-extended to n bytes (the decoder's convention).
std::vector<uint8_t> Extended(std::vector<uint8_t> p, size_t n) {
  if (p.size() < n) p.resize(n, 0);
  return p;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const size_t chunk = 1 + data[0] % 64;
  mav::Parser parser;
  mav::Frame frame;
  for (size_t pos = 1; pos < size; pos += chunk) {
    parser.Feed(data + pos, std::min(chunk, size - pos));
    while (parser.Next(&frame)) {
      const mav::MessageInfo* info = mav::FindMessage(frame.msgid);
      FUZZ_ASSERT(info != nullptr, "frame of an unknown id");
      FUZZ_ASSERT(frame.payload.size() == info->max_length, "payload not of max_length");
      const std::vector<uint8_t> packed = RepackById(frame.msgid, frame.payload);
      const std::vector<uint8_t> canonical = Canonical(frame.msgid, frame.payload);
      FUZZ_ASSERT(Extended(packed, info->max_length) == canonical,
                  "unpack -> pack changed the payload");
      mav::Frame again = frame;
      again.incompat_flags = 0;  // the encoder never signs
      again.payload = packed;
      mav::Parser reparse;
      reparse.Feed(mav::EncodeFrame(again));
      mav::Frame back;
      FUZZ_ASSERT(reparse.Next(&back), "a re-encoded frame does not parse");
      FUZZ_ASSERT(back.msgid == frame.msgid && back.seq == frame.seq &&
                      back.sysid == frame.sysid && back.compid == frame.compid &&
                      back.payload == canonical,
                  "encode -> parse changed the frame");
    }
  }
  return 0;
}
