#include "can/bus.hpp"

namespace pdr::can {

const char* to_string(RxStatus s) noexcept {
  switch (s) {
    case RxStatus::Frame: return "Frame";
    case RxStatus::ErrorFrame: return "ErrorFrame";
    case RxStatus::Empty: return "Empty";
    case RxStatus::Discarded: return "Discarded";
    case RxStatus::LinkDown: return "LinkDown";
    case RxStatus::NoDevice: return "NoDevice";
    case RxStatus::IoError: return "IoError";
  }
  return "Unknown";
}

const char* to_string(TxStatus s) noexcept {
  switch (s) {
    case TxStatus::Sent: return "Sent";
    case TxStatus::QueueFull: return "QueueFull";
    case TxStatus::LinkDown: return "LinkDown";
    case TxStatus::NoDevice: return "NoDevice";
    case TxStatus::InvalidFrame: return "InvalidFrame";
    case TxStatus::IoError: return "IoError";
  }
  return "Unknown";
}

const char* to_string(ServiceStatus s) noexcept {
  switch (s) {
    case ServiceStatus::Healthy: return "Healthy";
    case ServiceStatus::Waiting: return "Waiting";
    case ServiceStatus::Published: return "Published";
    case ServiceStatus::AwaitingAdoption: return "AwaitingAdoption";
  }
  return "Unknown";
}

RxStatus account_received(const can_frame& frame, BusStats& stats) noexcept {
  if ((frame.can_id & CAN_ERR_FLAG) != 0) {
    count_error_frame(decode_error_frame(frame), stats.error_frames);
    ++stats.rx_error_frames;
    return RxStatus::ErrorFrame;
  }
  ++stats.rx_frames;
  return RxStatus::Frame;
}

}  // namespace pdr::can
