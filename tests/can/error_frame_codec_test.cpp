// error_frame_codec: error classes from can_id, details from the payload within the DLC, and the
// per-class counts the buses keep.
#include "can/error_frame_codec.hpp"

#include <gtest/gtest.h>

#include "can_test_util.hpp"
#include "support/alloc_counter.hpp"

namespace pdr::can {
namespace {

using test::make_frame;

TEST(ErrorFrameCodecTest, DecodesClassesAndDetails) {
  const can_frame f = make_frame(CAN_ERR_FLAG | CAN_ERR_CRTL | CAN_ERR_PROT | CAN_ERR_CNT, CAN_ERR_DLC,
                                 {0, CAN_ERR_CRTL_TX_PASSIVE, CAN_ERR_PROT_STUFF, CAN_ERR_PROT_LOC_ACK, 0, 0, 130, 7});
  const ErrorFrameInfo e = decode_error_frame(f);
  ASSERT_EQ(e.status, CodecStatus::Ok);
  EXPECT_EQ(e.classes, CAN_ERR_CRTL | CAN_ERR_PROT | CAN_ERR_CNT);
  EXPECT_EQ(e.controller, CAN_ERR_CRTL_TX_PASSIVE);
  EXPECT_EQ(e.protocol_type, CAN_ERR_PROT_STUFF);
  EXPECT_EQ(e.protocol_location, CAN_ERR_PROT_LOC_ACK);
  EXPECT_EQ(e.tx_error_counter, 130);
  EXPECT_EQ(e.rx_error_counter, 7);
}

TEST(ErrorFrameCodecTest, RejectsDataFramesAndBadDlc) {
  EXPECT_EQ(decode_error_frame(make_frame(0x190, 8)).status, CodecStatus::NotErrorFrame);
  EXPECT_EQ(decode_error_frame(make_frame(CAN_ERR_FLAG | CAN_ERR_BUSOFF, 9)).status, CodecStatus::DlcInvalid);
}

TEST(ErrorFrameCodecTest, NeverReadsDetailsPastTheDlc) {
  const can_frame f = make_frame(CAN_ERR_FLAG | CAN_ERR_CRTL, 1, {0x55, 0xEE, 0xEE, 0xEE, 0xEE, 0xEE, 0xEE, 0xEE});
  const ErrorFrameInfo e = decode_error_frame(f);
  ASSERT_EQ(e.status, CodecStatus::Ok);
  EXPECT_EQ(e.lost_arbitration_bit, 0x55);
  EXPECT_EQ(e.controller, 0);
  EXPECT_EQ(e.rx_error_counter, 0);
}

TEST(ErrorFrameCodecTest, CountsEveryClassAndControllerState) {
  ErrorFrameCounts c{};
  count_error_frame(decode_error_frame(make_frame(CAN_ERR_FLAG | CAN_ERR_BUSOFF, 8)), c);
  count_error_frame(decode_error_frame(make_frame(CAN_ERR_FLAG | CAN_ERR_RESTARTED, 8)), c);
  count_error_frame(decode_error_frame(make_frame(CAN_ERR_FLAG | CAN_ERR_TX_TIMEOUT | CAN_ERR_ACK, 8)), c);
  count_error_frame(decode_error_frame(make_frame(CAN_ERR_FLAG | CAN_ERR_LOSTARB | CAN_ERR_TRX | CAN_ERR_BUSERROR, 8)), c);
  count_error_frame(decode_error_frame(make_frame(CAN_ERR_FLAG | CAN_ERR_CRTL, 8,
                                                  {0, CAN_ERR_CRTL_RX_OVERFLOW | CAN_ERR_CRTL_RX_WARNING})), c);
  count_error_frame(decode_error_frame(make_frame(CAN_ERR_FLAG | CAN_ERR_CRTL, 8,
                                                  {0, CAN_ERR_CRTL_TX_OVERFLOW | CAN_ERR_CRTL_RX_PASSIVE})), c);
  count_error_frame(decode_error_frame(make_frame(CAN_ERR_FLAG | CAN_ERR_CRTL, 8, {0, CAN_ERR_CRTL_ACTIVE})), c);
  count_error_frame(decode_error_frame(make_frame(CAN_ERR_FLAG | CAN_ERR_PROT, 8)), c);
  count_error_frame(decode_error_frame(make_frame(0x190, 8)), c);  // not an error frame: ignored
  EXPECT_EQ(c.total, 8U);
  EXPECT_EQ(c.bus_off, 1U);
  EXPECT_EQ(c.restarted, 1U);
  EXPECT_EQ(c.tx_timeout, 1U);
  EXPECT_EQ(c.no_ack, 1U);
  EXPECT_EQ(c.lost_arbitration, 1U);
  EXPECT_EQ(c.transceiver, 1U);
  EXPECT_EQ(c.bus_error, 1U);
  EXPECT_EQ(c.controller, 3U);
  EXPECT_EQ(c.controller_rx_overflow, 1U);
  EXPECT_EQ(c.controller_tx_overflow, 1U);
  EXPECT_EQ(c.error_warning, 1U);
  EXPECT_EQ(c.error_passive, 1U);
  EXPECT_EQ(c.error_active, 1U);
  EXPECT_EQ(c.protocol, 1U);
}

TEST(ErrorFrameCodecTest, StepDoesNotAllocate) {
  ErrorFrameCounts c{};
  const can_frame f = make_frame(CAN_ERR_FLAG | CAN_ERR_BUSOFF | CAN_ERR_CRTL, 8, {0, CAN_ERR_CRTL_TX_PASSIVE});
  pdr::test::AllocationCounter counter;
  for (int i = 0; i < 1000; ++i) count_error_frame(decode_error_frame(f), c);
  EXPECT_EQ(counter.allocations(), 0U);
  EXPECT_EQ(c.bus_off, 1000U);
}

}  // namespace
}  // namespace pdr::can
