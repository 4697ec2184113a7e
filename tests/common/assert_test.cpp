// The check tiers of common/assert.hpp and the number format of common/format.hpp. PDR_DEMAND is on
// in every build and aborts with the condition and its place; PDR_ASSERT aborts in debug builds and
// in release builds (NDEBUG) does not even evaluate its condition.
#include "common/assert.hpp"

#include <gtest/gtest.h>

#include "common/format.hpp"

namespace pdr {
namespace {

TEST(AssertTest, DemandAbortsWithTheConditionAndItsPlace) {
  EXPECT_DEATH(PDR_DEMAND(1 + 1 == 3), "PDR_DEMAND failed: 1 \\+ 1 == 3 at .*assert_test.cpp:[0-9]+");
  int evaluated = 0;
  PDR_DEMAND(++evaluated == 1);
  EXPECT_EQ(evaluated, 1) << "evaluated exactly once";
}

TEST(AssertTest, AssertIsADebugCheckOnly) {
  int evaluated = 0;
#ifdef NDEBUG
  PDR_ASSERT(++evaluated == 99);
  EXPECT_EQ(evaluated, 0) << "release builds do not evaluate the condition";
#else
  EXPECT_DEATH(PDR_ASSERT(++evaluated == 99), "PDR_ASSERT failed: \\+\\+evaluated == 99");
  PDR_ASSERT(++evaluated == 1);
  EXPECT_EQ(evaluated, 1);
#endif
}

TEST(FormatTest, IsPrintfsSixSignificantDigits) {
  EXPECT_EQ(format_number(0.3103), "0.3103");
  EXPECT_EQ(format_number(1e308), "1e+308");
  EXPECT_EQ(format_number(3.5136260869565215), "3.51363");
  EXPECT_EQ(format_number(-0.0), "-0");
  EXPECT_EQ(format_number(1.0 / 0.0), "inf");
  EXPECT_EQ(format_number(1e-4), "0.0001");
  EXPECT_EQ(format_number(4.9e-324), "4.94066e-324");
}

}  // namespace
}  // namespace pdr
