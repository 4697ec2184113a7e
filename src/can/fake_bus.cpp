#include "can/fake_bus.hpp"

#include <linux/can/error.h>

#include <cerrno>
#include <stdexcept>

#include "can/can_id.hpp"
#include "can/error_frame_codec.hpp"

namespace pdr::can {

FakeBus::FakeBus(const Config& config) : cycle_period_(config.cycle_period) {
  if (config.rx_capacity == 0 || config.tx_capacity == 0) {
    throw std::invalid_argument("FakeBus: rx_capacity and tx_capacity must be > 0");
  }
  if (config.cycle_period <= std::chrono::nanoseconds::zero()) {
    throw std::invalid_argument("FakeBus: cycle_period must be > 0");
  }
  rx_.resize(config.rx_capacity);
  sent_.resize(config.tx_capacity);
}

FakeBus::FakeBus() : FakeBus(Config{}) {}

bool FakeBus::push(const Entry& entry) noexcept {
  if (tail_ - head_ == rx_.size()) return false;
  Entry& slot = rx_[tail_ % rx_.size()];
  slot = entry;
  slot.live = true;
  ++tail_;
  ++live_;
  return true;
}

bool FakeBus::push_frame(const can_frame& frame, std::uint32_t delay_cycles) noexcept {
  Entry e{};
  e.kind = Kind::Frame;
  e.due = cycle_ + delay_cycles;
  e.frame = frame;
  return push(e);
}

bool FakeBus::push_error_frame(std::uint32_t error_classes, std::uint8_t controller,
                               std::uint32_t delay_cycles) noexcept {
  can_frame f{};
  f.can_id = CAN_ERR_FLAG | (error_classes & CAN_ERR_MASK);
  f.len = CAN_ERR_DLC;
  f.data[1] = controller;
  return push_frame(f, delay_cycles);
}

bool FakeBus::push_rx_fault(RxStatus fault, std::uint32_t delay_cycles) noexcept {
  if (!is_fault(fault)) return false;
  Entry e{};
  e.kind = Kind::Fault;
  e.fault = fault;
  e.due = cycle_ + delay_cycles;
  return push(e);
}

bool FakeBus::push_discard(std::uint32_t delay_cycles) noexcept {
  Entry e{};
  e.kind = Kind::Discard;
  e.due = cycle_ + delay_cycles;
  return push(e);
}

void FakeBus::add_kernel_drops(std::uint32_t frames) noexcept { pending_drops_ += frames; }

void FakeBus::fail_sends(TxStatus status, std::uint32_t count) noexcept {
  fail_status_ = status;
  fail_count_ = status == TxStatus::Sent ? 0 : count;
}

void FakeBus::set_link(Link link) noexcept {
  if (link == Link::Gone) unbound_.store(true, std::memory_order_release);
  const Link before = link_.exchange(link, std::memory_order_acq_rel);
  if (link != Link::Up && link != before) link_epoch_.fetch_add(1, std::memory_order_acq_rel);
}

void FakeBus::begin_cycle() noexcept {
  ++cycle_;
  if (rebind_published_.exchange(false, std::memory_order_acq_rel)) {
    unbound_.store(false, std::memory_order_release);
    ++stats_.reopens;
    rebind_requested_.store(false, std::memory_order_release);
  }
}

RxStatus FakeBus::fault(RxStatus status, RxInfo& info) noexcept {
  switch (status) {
    case RxStatus::LinkDown:
      info.error = ENETDOWN;
      ++stats_.rx_enetdown;
      rebind_requested_.store(true, std::memory_order_release);
      break;
    case RxStatus::NoDevice:
      info.error = ENODEV;
      ++stats_.rx_enodev;
      rebind_requested_.store(true, std::memory_order_release);
      break;
    default:
      info.error = EIO;
      ++stats_.rx_io_errors;
      break;
  }
  stats_.last_errno = info.error;
  return status;
}

RxStatus FakeBus::receive(can_frame& frame, RxInfo& info) noexcept {
  info = RxInfo{};
  const std::uint32_t epoch = link_epoch_.load(std::memory_order_acquire);
  const Link link = link_.load(std::memory_order_acquire);
  if (link != Link::Up && epoch != reported_epoch_) {
    reported_epoch_ = epoch;  // the kernel reports sk_err once; later reads see EAGAIN
    return fault(link == Link::Down ? RxStatus::LinkDown : RxStatus::NoDevice, info);
  }
  if (link != Link::Up || unbound_.load(std::memory_order_acquire)) return RxStatus::Empty;

  for (std::uint64_t i = head_; i < tail_; ++i) {
    Entry& e = rx_[i % rx_.size()];
    if (!e.live || e.due > cycle_) continue;
    e.live = false;
    --live_;
    while (head_ < tail_ && !rx_[head_ % rx_.size()].live) ++head_;

    switch (e.kind) {
      case Kind::Fault:
        return fault(e.fault, info);
      case Kind::Discard:
        ++stats_.rx_bad_size;
        ++stats_.rx_discarded;
        return RxStatus::Discarded;
      case Kind::Frame:
        break;
    }
    frame = e.frame;
    info.timestamp = cycle_period_ * static_cast<std::int64_t>(cycle_);
    info.clock = RxClock::Simulated;
    info.dropped_before = pending_drops_;
    if (pending_drops_ != 0) info.flags |= kRxKernelDrops;
    stats_.rx_kernel_dropped += pending_drops_;
    pending_drops_ = 0;
    return account_received(frame, stats_);
  }
  return RxStatus::Empty;
}

TxStatus FakeBus::send(const can_frame& frame) noexcept {
  if (!is_well_formed(frame)) {
    ++stats_.tx_invalid;
    return TxStatus::InvalidFrame;
  }
  const Link link = link_.load(std::memory_order_acquire);
  TxStatus status = TxStatus::Sent;
  if (fail_count_ > 0) {
    --fail_count_;
    status = fail_status_;
  } else if (link == Link::Down) {
    status = TxStatus::LinkDown;
  } else if (link == Link::Gone || unbound_.load(std::memory_order_acquire)) {
    status = TxStatus::NoDevice;
  }
  switch (status) {
    case TxStatus::Sent:
      break;
    case TxStatus::QueueFull:
      ++stats_.tx_enobufs;
      stats_.last_errno = ENOBUFS;
      return status;
    case TxStatus::LinkDown:
      ++stats_.tx_enetdown;
      stats_.last_errno = ENETDOWN;
      rebind_requested_.store(true, std::memory_order_release);
      return status;
    case TxStatus::NoDevice:
      ++stats_.tx_enodev;
      stats_.last_errno = ENXIO;
      rebind_requested_.store(true, std::memory_order_release);
      return status;
    case TxStatus::InvalidFrame:
      ++stats_.tx_invalid;
      return status;
    case TxStatus::IoError:
      ++stats_.tx_io_errors;
      stats_.last_errno = EIO;
      return status;
  }
  if (sent_size_ < sent_.size()) {
    sent_[sent_size_++] = SentFrame{frame, cycle_};
  } else {
    ++sent_overflow_;
  }
  ++stats_.tx_frames;
  return TxStatus::Sent;
}

ServiceStatus FakeBus::service() noexcept {
  if (!rebind_requested_.load(std::memory_order_acquire)) return ServiceStatus::Healthy;
  if (rebind_published_.load(std::memory_order_acquire)) return ServiceStatus::AwaitingAdoption;
  if (link_.load(std::memory_order_acquire) != Link::Up) return ServiceStatus::Waiting;
  rebind_published_.store(true, std::memory_order_release);
  return ServiceStatus::Published;
}

}  // namespace pdr::can
