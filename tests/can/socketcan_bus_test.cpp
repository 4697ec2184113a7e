// SocketCanBus, the parts testable without kernel CAN: constructor errors (EAFNOSUPPORT on a host
// without PF_CAN, ENODEV where CAN exists but the interface does not) and the exact filters (id and
// format exact, remote frames of the id passed), checked against the kernel's match rule. The kernel path itself is in socketcan_vcan_test (label vcan).
#include "can/socketcan_bus.hpp"

#include <linux/can/error.h>

#include <gtest/gtest.h>

#include <cerrno>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <system_error>
#include <vector>

namespace pdr::can {
namespace {

/// The raw socket's receive rule (net/can/af_can.c): a frame matches when
/// (can_id & mask) == (filter.can_id & mask); error frames never match data filters.
bool kernel_accepts(const std::vector<can_filter>& filters, canid_t can_id) {
  if ((can_id & CAN_ERR_FLAG) != 0) return false;
  for (const can_filter& f : filters) {
    if ((can_id & f.can_mask) == (f.can_id & f.can_mask)) return true;
  }
  return false;
}

TEST(SocketCanBusTest, ConstructorThrowsSystemErrorNamingInterfaceAndErrno) {
  SocketCanBus::Config config;
  config.interface = "no_such_can9";
  config.rx_ids = {{0x190, false}};
  try {
    SocketCanBus bus(config);
    FAIL() << "opening a non-existent CAN interface must throw";
  } catch (const std::system_error& e) {
    const int err = e.code().value();
    const std::string what = e.what();
    // Here (no kernel CAN): "socket no_such_can9: Address family not supported by protocol".
    // With kernel CAN: "SIOCGIFINDEX no_such_can9: No such device".
    EXPECT_TRUE(err == EAFNOSUPPORT || err == ENODEV) << err << " " << what;
    EXPECT_EQ(e.code().category(), std::generic_category());
    EXPECT_NE(what.find("no_such_can9"), std::string::npos) << what;
    EXPECT_NE(what.find(std::generic_category().message(err)), std::string::npos) << what;
    if (err == EAFNOSUPPORT) {
      EXPECT_EQ(what.rfind("socket no_such_can9", 0), 0U) << what;
    } else {
      EXPECT_EQ(what.rfind("SIOCGIFINDEX no_such_can9", 0), 0U) << what;
    }
    std::printf("[ INFO     ] %s (errno %d)\n", what.c_str(), err);
  }
}

TEST(SocketCanBusTest, RejectsBadInterfaceNamesBeforeAnySyscall) {
  SocketCanBus::Config config;
  config.interface = "";
  EXPECT_THROW(SocketCanBus{config}, std::invalid_argument);
  config.interface = "sixteen_chars_xx";  // IFNAMSIZ counts the terminating NUL
  EXPECT_THROW(SocketCanBus{config}, std::invalid_argument);
  config.interface = "can0";
  config.rx_ids = {{0x800, false}};
  EXPECT_THROW(SocketCanBus{config}, std::invalid_argument);
}

TEST(SocketCanBusTest, ExactFiltersSeparateStandardAndExtendedIdsAndPassRemoteFrames) {
  const std::vector<CanId> ids = {{0x190, false}, {0x1ABCDE90, true}, {0x080, false}};
  const std::vector<can_filter> filters = make_exact_filters(ids);
  ASSERT_EQ(filters.size(), 3U);
  EXPECT_EQ(filters[0].can_id, 0x190U);
  EXPECT_EQ(filters[0].can_mask, CAN_EFF_FLAG | CAN_SFF_MASK);
  EXPECT_EQ(filters[1].can_id, 0x1ABCDE90U | CAN_EFF_FLAG);
  EXPECT_EQ(filters[1].can_mask, CAN_EFF_FLAG | CAN_EFF_MASK);

  EXPECT_TRUE(kernel_accepts(filters, 0x190));
  EXPECT_TRUE(kernel_accepts(filters, 0x080));
  EXPECT_TRUE(kernel_accepts(filters, 0x1ABCDE90 | CAN_EFF_FLAG));
  EXPECT_FALSE(kernel_accepts(filters, 0x190 | CAN_EFF_FLAG)) << "extended 0x190 is another id";
  EXPECT_FALSE(kernel_accepts(filters, 0x1ABCDE90 & CAN_SFF_MASK)) << "standard low bits of the extended id";
  EXPECT_TRUE(kernel_accepts(filters, 0x190 | CAN_RTR_FLAG)) << "remote frames of a filtered id come through";
  EXPECT_TRUE(kernel_accepts(filters, 0x1ABCDE90 | CAN_EFF_FLAG | CAN_RTR_FLAG));
  EXPECT_FALSE(kernel_accepts(filters, 0x190 | CAN_EFF_FLAG | CAN_RTR_FLAG)) << "but only in the id's format";
  EXPECT_FALSE(kernel_accepts(filters, 0x191 | CAN_RTR_FLAG));
  EXPECT_FALSE(kernel_accepts(filters, 0x191));
  EXPECT_FALSE(kernel_accepts(filters, 0x1ABCDE91 | CAN_EFF_FLAG));
  EXPECT_FALSE(kernel_accepts(filters, CAN_ERR_FLAG | CAN_ERR_BUSOFF));
  EXPECT_TRUE(make_exact_filters({}).empty());
}

TEST(SocketCanBusTest, ExactFiltersRejectInvalidIds) {
  const std::vector<CanId> too_wide = {{0x800, false}};
  EXPECT_THROW(make_exact_filters(too_wide), std::invalid_argument);
  const std::vector<CanId> too_wide_ext = {{0x20000000, true}};
  EXPECT_THROW(make_exact_filters(too_wide_ext), std::invalid_argument);
  const std::vector<CanId> too_many(CAN_RAW_FILTER_MAX + 1, CanId{0x1, false});
  EXPECT_THROW(make_exact_filters(too_many), std::invalid_argument);
}

TEST(SocketCanBusTest, DefaultErrorMaskCoversTheFaultClasses) {
  constexpr can_err_mask_t m = SocketCanBus::kDefaultErrorMask;
  EXPECT_NE(m & CAN_ERR_BUSOFF, 0U);
  EXPECT_NE(m & CAN_ERR_CRTL, 0U);
  EXPECT_NE(m & CAN_ERR_RESTARTED, 0U);
  EXPECT_NE(m & CAN_ERR_PROT, 0U);
  EXPECT_NE(m & CAN_ERR_TX_TIMEOUT, 0U);
  EXPECT_EQ(m & CAN_ERR_BUSERROR, 0U) << "bus errors may flood the RT thread";
}

}  // namespace
}  // namespace pdr::can
