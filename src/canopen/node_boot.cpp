#include "canopen/node_boot.hpp"

#include <cstdio>
#include <stdexcept>
#include <utility>

namespace pdr::canopen {

namespace {

std::uint32_t low_bytes(std::uint32_t v, std::uint8_t size) noexcept {
  return size == 0 || size >= 4 ? v : v & ((1U << (8U * size)) - 1U);
}

std::string hex(std::uint32_t v, int digits) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%0*X", digits, v);
  return buf;
}

std::string object(ObjectAddress at) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%04X:%02X", at.index, at.sub);
  return buf;
}

/// The value read as a signed integer of `size` bytes.
std::int64_t as_signed(std::uint32_t v, std::uint8_t size) noexcept {
  switch (size) {
    case 1: return static_cast<std::int8_t>(v & 0xFF);
    case 2: return static_cast<std::int16_t>(v & 0xFFFF);
    default: return static_cast<std::int32_t>(v);
  }
}

std::string expectation(const BootStep& s) {
  switch (s.check) {
    case BootStep::Check::None: return "";
    case BootStep::Check::Equal:
      return s.mask == 0xFFFFFFFF ? "expected " + hex(s.value, 8)
                                  : "expected " + hex(s.value & s.mask, 8) + " under mask " + hex(s.mask, 8);
    case BootStep::Check::AtLeast: return "expected at least " + std::to_string(s.bound);
    case BootStep::Check::AtMost: return "expected at most " + std::to_string(s.bound);
  }
  return "";
}

std::string describe(const BootStep& s) {
  switch (s.kind) {
    case BootStep::Kind::ResetCommunication: return s.what + ": NMT reset communication";
    case BootStep::Kind::Start: return s.what + ": NMT start";
    case BootStep::Kind::Read:
      return s.what + ": read " + object(s.at) + (s.check != BootStep::Check::None ? ", " + expectation(s) : "");
    case BootStep::Kind::Write:
      return s.what + ": write " + object(s.at) + " = " + hex(s.value, 2 * s.size) +
             (s.check != BootStep::Check::None ? ", read back" : "");
  }
  return s.what;
}

/// True when `got` passes the step's check.
bool passes(const BootStep& s, std::uint32_t got) noexcept {
  switch (s.check) {
    case BootStep::Check::None: return true;
    case BootStep::Check::Equal: {
      const std::uint32_t m = s.kind == BootStep::Kind::Write ? s.mask & low_bytes(0xFFFFFFFF, s.size) : s.mask;
      return (got & m) == (s.value & m);
    }
    case BootStep::Check::AtLeast: return as_signed(got, s.size) >= s.bound;
    case BootStep::Check::AtMost: return as_signed(got, s.size) <= s.bound;
  }
  return false;
}

}  // namespace

const char* to_string(BootStatus s) noexcept {
  switch (s) {
    case BootStatus::Idle: return "idle";
    case BootStatus::Running: return "booting";
    case BootStatus::Done: return "booted";
    case BootStatus::Failed: return "boot failed";
  }
  return "unknown";
}

const char* to_string(BootFailure f) noexcept {
  switch (f) {
    case BootFailure::None: return "none";
    case BootFailure::NoBootUp: return "no boot-up";
    case BootFailure::NotOperational: return "not operational";
    case BootFailure::SdoTimeout: return "SDO timeout";
    case BootFailure::SdoAbort: return "SDO abort";
    case BootFailure::Segmented: return "object too large";
    case BootFailure::Mismatch: return "mismatch";
  }
  return "unknown";
}

NodeBoot::NodeBoot(BootSettings settings, std::vector<BootStep> script)
    : settings_(settings), script_(std::move(script)), values_(script_.size(), 0) {
  if (!is_valid_node(settings_.node))
    throw std::invalid_argument("NodeBoot: node id " + std::to_string(settings_.node) + " outside 1..127");
  if (settings_.boot_timeout.count() <= 0 || settings_.sdo_timeout.count() <= 0)
    throw std::invalid_argument("NodeBoot: boot_timeout and sdo_timeout must be > 0");
  if (settings_.boot_retries < 0 || settings_.sdo_retries < 0)
    throw std::invalid_argument("NodeBoot: boot_retries and sdo_retries must be >= 0");
  for (const BootStep& s : script_) {
    if (s.kind == BootStep::Kind::Write && (s.size < 1 || s.size > 4))
      throw std::invalid_argument("NodeBoot: step '" + s.what + "' writes " + std::to_string(s.size) +
                                  " bytes (an expedited SDO carries 1..4)");
    if ((s.check == BootStep::Check::AtLeast || s.check == BootStep::Check::AtMost) && s.size != 1 &&
        s.size != 2 && s.size != 4)
      throw std::invalid_argument("NodeBoot: step '" + s.what + "' compares a signed integer of " +
                                  std::to_string(s.size) + " bytes (1, 2 or 4)");
  }
}

void NodeBoot::start(std::chrono::nanoseconds now, FrameSink& sink) {
  status_ = BootStatus::Running;
  failure_ = BootFailure::None;
  failure_code_ = 0;
  started_ = now;
  took_ = std::chrono::nanoseconds{0};
  records_.clear();
  begin_step(0, now, sink);
}

void NodeBoot::begin_step(std::size_t index, std::chrono::nanoseconds now, FrameSink& sink) {
  index_ = index;
  if (index_ >= script_.size()) {
    status_ = BootStatus::Done;
    took_ = now - started_;
    return;
  }
  const BootStep& s = script_[index_];
  step_started_ = now;
  attempts_ = 0;
  switch (s.kind) {
    case BootStep::Kind::ResetCommunication:
      request_ = make_nmt(NmtCommand::ResetCommunication, settings_.node);
      phase_ = Phase::AwaitBootUp;
      break;
    case BootStep::Kind::Start:
      request_ = make_nmt(NmtCommand::Start, settings_.node);
      phase_ = Phase::AwaitOperational;
      break;
    case BootStep::Kind::Read:
      request_ = make_sdo_upload(settings_.node, s.at);
      phase_ = Phase::AwaitReply;
      break;
    case BootStep::Kind::Write:
      request_ = make_sdo_download(settings_.node, s.at, s.value, s.size);
      phase_ = Phase::AwaitReply;
      break;
  }
  transmit(now, sink);
}

/// Sends the current request. A frame the sink refuses counts as sent and lost: its timeout and
/// retries bound the wait all the same.
void NodeBoot::transmit(std::chrono::nanoseconds now, FrameSink& sink) {
  (void)sink.send(request_);
  ++attempts_;
  deadline_ = now + timeout_of_phase();
}

std::chrono::nanoseconds NodeBoot::timeout_of_phase() const noexcept {
  return phase_ == Phase::AwaitBootUp || phase_ == Phase::AwaitOperational
             ? std::chrono::nanoseconds(settings_.boot_timeout)
             : std::chrono::nanoseconds(settings_.sdo_timeout);
}

int NodeBoot::retries_of_phase() const noexcept {
  // NMT start is not repeated: a node that took it and stays silent has no heartbeat producer
  // (0x1017 = 0), which a repeat does not change.
  if (phase_ == Phase::AwaitOperational) return 0;
  return phase_ == Phase::AwaitBootUp ? settings_.boot_retries : settings_.sdo_retries;
}

void NodeBoot::finish_step(std::chrono::nanoseconds now, FrameSink& sink, std::uint32_t value) {
  values_[index_] = value;
  records_.push_back({index_, now - step_started_, attempts_, value});
  begin_step(index_ + 1, now, sink);
}

void NodeBoot::fail(BootFailure why, std::uint32_t code) {
  status_ = BootStatus::Failed;
  failure_ = why;
  failure_code_ = code;
}

void NodeBoot::poll(std::chrono::nanoseconds now, FrameSink& sink) {
  if (status_ != BootStatus::Running || now < deadline_) return;
  if (attempts_ <= retries_of_phase()) {
    transmit(now, sink);
    return;
  }
  switch (phase_) {
    case Phase::AwaitBootUp: fail(BootFailure::NoBootUp); break;
    case Phase::AwaitOperational: fail(BootFailure::NotOperational); break;
    default:
      // CiA 301: the client that gives up tells the server so.
      (void)sink.send(make_sdo_abort(settings_.node, script_[index_].at, abort_code::kTimeout, false));
      fail(BootFailure::SdoTimeout);
      break;
  }
}

bool NodeBoot::on_frame(const can_frame& frame, std::chrono::nanoseconds now, FrameSink& sink) {
  if (heartbeat_node(frame) == settings_.node) {
    const HeartbeatFrame hb = decode_heartbeat(frame, settings_.node);
    if (hb.status != can::CodecStatus::Ok || status_ != BootStatus::Running) return true;
    if (hb.state == NmtState::BootUp) {
      if (phase_ == Phase::AwaitBootUp) {
        finish_step(now, sink);
      } else {
        // The node reset itself in the middle of its configuration: it is pre-operational with its
        // defaults again, so the configuration starts over (after the reset step, if any).
        std::size_t after_reset = 0;
        for (std::size_t i = 0; i < script_.size(); ++i)
          if (script_[i].kind == BootStep::Kind::ResetCommunication) {
            after_reset = i + 1;
            break;
          }
        begin_step(after_reset, now, sink);
      }
    } else if (hb.state == NmtState::Operational && phase_ == Phase::AwaitOperational) {
      finish_step(now, sink);
    }
    return true;
  }
  if ((frame.can_id & (CAN_EFF_FLAG | CAN_ERR_FLAG | CAN_RTR_FLAG)) == 0 &&
      (frame.can_id & CAN_SFF_MASK) == kSdoResponseBase + settings_.node) {
    const SdoReply reply = decode_sdo_reply(frame, settings_.node);
    if (reply.status == can::CodecStatus::Ok && status_ == BootStatus::Running) on_sdo(reply, now, sink);
    return true;
  }
  return false;
}

void NodeBoot::on_sdo(const SdoReply& reply, std::chrono::nanoseconds now, FrameSink& sink) {
  if (phase_ != Phase::AwaitReply && phase_ != Phase::AwaitReadBack) return;
  const BootStep& s = script_[index_];
  if (reply.at != s.at) return;  // a stray or late reply to an earlier request
  switch (reply.kind) {
    case SdoReplyKind::Abort: fail(BootFailure::SdoAbort, reply.value); return;
    case SdoReplyKind::Segmented:
      (void)sink.send(make_sdo_abort(settings_.node, s.at, abort_code::kLengthTooHigh, false));
      fail(BootFailure::Segmented, reply.value);
      return;
    case SdoReplyKind::DownloadDone:
      if (s.kind != BootStep::Kind::Write || phase_ != Phase::AwaitReply) return;  // not an answer to this
      if (s.check == BootStep::Check::None) {
        finish_step(now, sink);
        return;
      }
      phase_ = Phase::AwaitReadBack;
      request_ = make_sdo_upload(settings_.node, s.at);
      attempts_ = 0;
      transmit(now, sink);
      return;
    case SdoReplyKind::UploadData: {
      if (s.kind == BootStep::Kind::Write && phase_ != Phase::AwaitReadBack) return;
      // Compared as numbers, zero-extended: a server may answer a u8 object with 1 byte or with 4.
      const std::uint32_t got = reply.value;
      if (!passes(s, got)) {
        fail(BootFailure::Mismatch, got);
        return;
      }
      finish_step(now, sink, got);
      return;
    }
  }
}

std::vector<BootStepRecord> NodeBoot::take_records() { return std::exchange(records_, {}); }

std::string NodeBoot::failure_text() const {
  if (status_ != BootStatus::Failed) return "";
  const BootStep& s = script_[index_];
  std::string t = "node " + std::to_string(settings_.node) + " step " + std::to_string(index_ + 1) + "/" +
                  std::to_string(script_.size()) + " (" + describe(s) + "): ";
  const auto ms = [](std::chrono::milliseconds d) { return std::to_string(d.count()) + " ms"; };
  switch (failure_) {
    case BootFailure::None: return "";
    case BootFailure::NoBootUp:
      return t + "no boot-up message within " + ms(settings_.boot_timeout) + " of the reset (sent " +
             std::to_string(attempts_) + " times)";
    case BootFailure::NotOperational:
      return t + "no heartbeat saying operational within " + ms(settings_.boot_timeout) + " of NMT start";
    case BootFailure::SdoTimeout:
      return t + "no SDO reply within " + ms(settings_.sdo_timeout) + " (sent " + std::to_string(attempts_) +
             " times)";
    case BootFailure::SdoAbort: return t + "SDO abort " + hex(failure_code_, 8) + " (" + abort_text(failure_code_) + ")";
    case BootFailure::Segmented:
      return t + "the object holds " + std::to_string(failure_code_) +
             " bytes, more than an expedited SDO carries";
    case BootFailure::Mismatch:
      if (s.check == BootStep::Check::AtLeast || s.check == BootStep::Check::AtMost)
        return t + "read " + std::to_string(as_signed(failure_code_, s.size)) + ", " + expectation(s);
      return t + (s.kind == BootStep::Kind::Write ? "read back " + hex(failure_code_, 8) + ", wrote " + hex(s.value, 2 * s.size)
                                                  : "read " + hex(failure_code_, 8) + ", " + expectation(s));
  }
  return t;
}

}  // namespace pdr::canopen
