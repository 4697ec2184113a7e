#include "can/bus_load.hpp"

#include <linux/can/netlink.h>
#include <linux/if_link.h>
#include <linux/netlink.h>
#include <linux/rtnetlink.h>

#include <gtest/gtest.h>

#include <array>
#include <cstring>
#include <span>
#include <vector>

namespace pdr::can {
namespace {

// The worst-case lengths of the CAN schedulability literature (Davis et al. 2007): 135 bits for a
// standard 8-byte frame, 160 for an extended one; an empty standard frame 47 bits + 8 stuff bits.
TEST(BusLoadTest, WorstCaseFrameLengthsAreTheLiteraturesFigures) {
  EXPECT_EQ(worst_case_frame_bits(8, false), 135U);
  EXPECT_EQ(worst_case_frame_bits(8, true), 160U);
  EXPECT_EQ(worst_case_frame_bits(0, false), 55U);
  EXPECT_EQ(worst_case_frame_bits(4, false), 95U);
  EXPECT_EQ(worst_case_frame_bits(1, false), 65U);
}

TEST(BusLoadTest, LoadIsJudgedAgainstFiftyAndNinetyPercent) {
  // pdrd's default frames at 1 kHz: SYNC (0 bytes), encoder (8), valve (4): 285 bits per cycle.
  const std::vector<PeriodicFrame> frames = {{"SYNC", 0, false, 1000}, {"encoder", 8, false, 1000}, {"valve", 4, false, 1000}};
  const BusLoad at_1m = judge_bus_load(frames, 1000000, "bus.bitrate_bps");
  EXPECT_DOUBLE_EQ(at_1m.bits_per_s, 285000.0);
  EXPECT_EQ(at_1m.level, BusLoad::Level::Ok);
  EXPECT_EQ(judge_bus_load(frames, 500000, "x").level, BusLoad::Level::Warning);   // 57 %
  EXPECT_EQ(judge_bus_load(frames, 250000, "x").level, BusLoad::Level::Refused);   // 114 %
  EXPECT_EQ(judge_bus_load(frames, 570000, "x").level, BusLoad::Level::Ok);        // exactly 50 %
  EXPECT_EQ(judge_bus_load(frames, 316666, "x").level, BusLoad::Level::Refused);   // 90.0001 %
  EXPECT_EQ(judge_bus_load(frames, 316667, "x").level, BusLoad::Level::Warning);   // 89.9999 %
  EXPECT_EQ(judge_bus_load(frames, std::nullopt, "vcan").level, BusLoad::Level::Unknown);
  const std::string t = judge_bus_load(frames, 500000, "the interface can0").text();
  EXPECT_NE(t.find("285.0 kbit/s worst case = 57.0 % of 500.0 kbit/s (the interface can0)"), std::string::npos) << t;
  EXPECT_NE(judge_bus_load(frames, std::nullopt, "CAN over UDP").text().find("set bus.bitrate_bps"), std::string::npos);
}

/// A netlink message being built: a fixed buffer (GCC 12's -Warray-bounds misreads vector growth
/// here) and its length.
struct Message {
  std::array<std::uint8_t, 512> bytes{};
  std::size_t size = 0;
  std::span<const std::uint8_t> span() const { return {bytes.data(), size}; }
  /// Appends an attribute; returns its offset (for nesting: close() sets its length).
  std::size_t attr(unsigned short type, const void* data, std::size_t n) {
    const std::size_t at = size;
    rtattr a{static_cast<unsigned short>(RTA_LENGTH(n)), type};
    std::memcpy(bytes.data() + at, &a, sizeof a);
    if (n) std::memcpy(bytes.data() + at + RTA_LENGTH(0), data, n);
    size = at + RTA_SPACE(n);
    return at;
  }
  /// A nested attribute's length, once its children are appended.
  void close(std::size_t at) {
    rtattr a;
    std::memcpy(&a, bytes.data() + at, sizeof a);
    a.rta_len = static_cast<unsigned short>(size - at);
    std::memcpy(bytes.data() + at, &a, sizeof a);
  }
};

/// An RTM_NEWLINK message as the kernel sends it for a CAN interface at `bitrate`.
Message link_message(std::uint32_t bitrate) {
  Message m;
  m.size = NLMSG_LENGTH(sizeof(ifinfomsg));
  m.attr(IFLA_IFNAME, "can0", 5);
  const std::size_t linkinfo = m.attr(IFLA_LINKINFO | NLA_F_NESTED, nullptr, 0);
  m.attr(IFLA_INFO_KIND, "can", 4);
  const std::size_t data = m.attr(IFLA_INFO_DATA | NLA_F_NESTED, nullptr, 0);
  const std::uint32_t state = CAN_STATE_ERROR_ACTIVE;
  m.attr(IFLA_CAN_STATE, &state, sizeof state);
  can_bittiming bt{};
  bt.bitrate = bitrate;
  bt.sample_point = 875;
  m.attr(IFLA_CAN_BITTIMING, &bt, sizeof bt);
  m.close(data);
  m.close(linkinfo);
  nlmsghdr h{};
  h.nlmsg_len = static_cast<std::uint32_t>(m.size);
  h.nlmsg_type = RTM_NEWLINK;
  std::memcpy(m.bytes.data(), &h, sizeof h);
  return m;
}

TEST(BusLoadTest, TheBitrateIsFoundInsideTheNestedLinkInfo) {
  EXPECT_EQ(bitrate_of_link_message(link_message(500000).span()), 500000U);
  EXPECT_EQ(bitrate_of_link_message(link_message(125000).span()), 125000U);
  EXPECT_EQ(bitrate_of_link_message(link_message(0).span()), std::nullopt) << "no bit timing set";
}

TEST(BusLoadTest, ATruncatedOrCorruptMessageGivesNoBitrateAndIsNeverReadPastItsEnd) {
  const Message full = link_message(500000);
  for (std::size_t n = 0; n < full.size; ++n) {
    Message cut = full;
    cut.size = n;
    if (n >= sizeof(nlmsghdr)) {  // a header that claims only what is there
      nlmsghdr h;
      std::memcpy(&h, cut.bytes.data(), sizeof h);
      h.nlmsg_len = static_cast<std::uint32_t>(n);
      std::memcpy(cut.bytes.data(), &h, sizeof h);
    }
    EXPECT_EQ(bitrate_of_link_message(cut.span()), std::nullopt) << n << " of " << full.size << " bytes";
  }
  Message bad = full;
  nlmsghdr h;
  std::memcpy(&h, bad.bytes.data(), sizeof h);
  h.nlmsg_len = static_cast<std::uint32_t>(bad.size + 100);  // claims more than it has
  std::memcpy(bad.bytes.data(), &h, sizeof h);
  EXPECT_EQ(bitrate_of_link_message(bad.span()), std::nullopt);
}

TEST(BusLoadTest, InterfacesWithoutCanBitTimingHaveNoBitrate) {
  EXPECT_EQ(interface_bitrate("lo"), std::nullopt);
  EXPECT_EQ(interface_bitrate("nosuchcan9"), std::nullopt);
}

}  // namespace
}  // namespace pdr::can
