# src/common: the check tiers and the number format.
pdr_add_test(assert_test assert_test.cpp LIBS pdr::common)
