#pragma once
/// @file
/// InprocPlantBus: a can::Bus with the manipulator behind it, in the same process and without a
/// syscall, for the loop benchmark. send(valve RPDO) latches the spool set-point; send(SYNC) advances
/// the plant one period (exact ZOH, gear harmonics at its input) and queues the encoder PDO that the
/// next cycle's receive() returns. RT-safe: wait-free (no allocation after construction).

#include <cmath>
#include <numbers>

#include "can/bus.hpp"
#include "can/bus_settings.hpp"
#include "control/plant_model.hpp"
#include "control/transfer_function.hpp"

namespace pdr::bench {

class InprocPlantBus final : public can::Bus {
 public:
  InprocPlantBus(const can::FrameLayout& layout, double ts_s)
      : layout_(layout),
        ts_s_(ts_s),
        plant_(control::PlantModel::zoh(control::TransferFunction({0.3103}, {0.8681, 1.0}), 0.8342, ts_s)) {}

  void begin_cycle() noexcept override {}
  can::RxStatus receive(can_frame& frame, can::RxInfo& info) noexcept override {
    if (!pending_) return can::RxStatus::Empty;
    pending_ = false;
    frame = encoder_;
    info = can::RxInfo{};
    return can::account_received(frame, stats_);
  }
  can::TxStatus send(const can_frame& frame) noexcept override {
    ++stats_.tx_frames;
    const can::ValveCommand v = can::decode_valve(frame, layout_.valve);
    if (v.status == can::CodecStatus::Ok) {
      u_ = v.spool_percent / 10.0;
    } else if (can::is_sync(frame, layout_.sync)) {
      const double t = static_cast<double>(k_++) * ts_s_;
      const double d = 0.5 * std::sin(2.0 * std::numbers::pi * 0.23 * t) + 0.25 * std::sin(2.0 * std::numbers::pi * 0.46 * t + 0.5);
      plant_.update(u_ + d);
      pending_ = can::encode_encoder(0, plant_.output(), layout_.encoder, encoder_) == can::CodecStatus::Ok;
    }
    return can::TxStatus::Sent;
  }
  const can::BusStats& stats() const noexcept override { return stats_; }
  can::ServiceStatus service() noexcept override { return can::ServiceStatus::Healthy; }
  double y() const noexcept { return plant_.output(); }

 private:
  can::FrameLayout layout_;
  double ts_s_;
  control::PlantModel plant_;
  can::BusStats stats_{};
  can_frame encoder_{};
  bool pending_ = false;
  double u_ = 0.0;
  long k_ = 0;
};

}  // namespace pdr::bench
