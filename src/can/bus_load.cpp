#include "can/bus_load.hpp"

#include <linux/can/netlink.h>
#include <linux/if_link.h>
#include <linux/netlink.h>
#include <linux/rtnetlink.h>
#include <net/if.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>

namespace pdr::can {

namespace {

std::string kbit(double bits_per_s) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f kbit/s", bits_per_s / 1e3);
  return buf;
}

/// The attributes in [p, end): calls f(type, payload, length) for each well-formed one.
template <class F>
void for_each_attribute(const std::uint8_t* p, const std::uint8_t* end, F&& f) {
  while (end - p >= static_cast<std::ptrdiff_t>(sizeof(rtattr))) {
    rtattr a;
    std::memcpy(&a, p, sizeof a);
    if (a.rta_len < sizeof(rtattr) || a.rta_len > end - p) return;
    f(a.rta_type & NLA_TYPE_MASK, p + RTA_LENGTH(0), a.rta_len - RTA_LENGTH(0));
    const std::size_t step = RTA_ALIGN(a.rta_len);
    if (step > static_cast<std::size_t>(end - p)) return;
    p += step;
  }
}

}  // namespace

std::string BusLoad::text() const {
  std::string t = "bus load " + kbit(bits_per_s) + " worst case";
  if (!bitrate_bps) return t + "; bitrate unknown (" + bitrate_from + "): set bus.bitrate_bps to check it";
  char pct[32];
  std::snprintf(pct, sizeof pct, "%.1f %%", 100.0 * bits_per_s / *bitrate_bps);
  t += " = " + std::string(pct) + " of " + kbit(*bitrate_bps) + " (" + bitrate_from + ")";
  if (level == Level::Warning) t += ", above the 50 % that leaves room for SDO, EMCY and retransmissions";
  if (level == Level::Refused) t += ", above 90 %: frames would be late or lost (lower loop.rate_hz, raise the bitrate, or shorten frames)";
  return t;
}

BusLoad judge_bus_load(const std::vector<PeriodicFrame>& frames, std::optional<std::uint32_t> bitrate_bps,
                       std::string bitrate_from) {
  BusLoad b;
  for (const PeriodicFrame& f : frames) b.bits_per_s += f.bits_per_s();
  b.bitrate_bps = bitrate_bps;
  b.bitrate_from = std::move(bitrate_from);
  if (!bitrate_bps || *bitrate_bps == 0) {
    b.bitrate_bps.reset();
    b.level = BusLoad::Level::Unknown;
    return b;
  }
  const double load = b.bits_per_s / *bitrate_bps;
  b.level = load > BusLoad::kRefuseAbove ? BusLoad::Level::Refused
            : load > BusLoad::kWarnAbove ? BusLoad::Level::Warning
                                         : BusLoad::Level::Ok;
  return b;
}

std::optional<std::uint32_t> bitrate_of_link_message(std::span<const std::uint8_t> m) {
  if (m.size() < NLMSG_LENGTH(sizeof(ifinfomsg))) return std::nullopt;
  nlmsghdr h;
  std::memcpy(&h, m.data(), sizeof h);
  if (h.nlmsg_type != RTM_NEWLINK || h.nlmsg_len > m.size() || h.nlmsg_len < NLMSG_LENGTH(sizeof(ifinfomsg)))
    return std::nullopt;
  const std::uint8_t* begin = m.data() + NLMSG_LENGTH(sizeof(ifinfomsg));
  const std::uint8_t* end = m.data() + h.nlmsg_len;
  std::optional<std::uint32_t> bitrate;
  for_each_attribute(begin, end, [&](unsigned type, const std::uint8_t* p, std::size_t n) {
    if (type != IFLA_LINKINFO) return;
    for_each_attribute(p, p + n, [&](unsigned t2, const std::uint8_t* p2, std::size_t n2) {
      if (t2 != IFLA_INFO_DATA) return;
      for_each_attribute(p2, p2 + n2, [&](unsigned t3, const std::uint8_t* p3, std::size_t n3) {
        if (t3 != IFLA_CAN_BITTIMING || n3 < sizeof(can_bittiming)) return;
        can_bittiming bt;
        std::memcpy(&bt, p3, sizeof bt);
        if (bt.bitrate != 0) bitrate = bt.bitrate;
      });
    });
  });
  return bitrate;
}

std::optional<std::uint32_t> interface_bitrate(const std::string& interface) {
  const unsigned index = if_nametoindex(interface.c_str());
  if (index == 0) return std::nullopt;
  const int fd = ::socket(AF_NETLINK, SOCK_RAW | SOCK_CLOEXEC, NETLINK_ROUTE);
  if (fd < 0) return std::nullopt;
  struct {
    nlmsghdr h;
    ifinfomsg i;
  } req{};
  req.h.nlmsg_len = NLMSG_LENGTH(sizeof(ifinfomsg));
  req.h.nlmsg_type = RTM_GETLINK;
  req.h.nlmsg_flags = NLM_F_REQUEST;
  req.h.nlmsg_seq = 1;
  req.i.ifi_family = AF_UNSPEC;
  req.i.ifi_index = static_cast<int>(index);
  std::optional<std::uint32_t> bitrate;
  timeval tv{1, 0};  // the kernel answers at once; a bound all the same
  (void)::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  if (::send(fd, &req, req.h.nlmsg_len, 0) == static_cast<ssize_t>(req.h.nlmsg_len)) {
    std::uint8_t buf[16384];
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n > 0) bitrate = bitrate_of_link_message({buf, static_cast<std::size_t>(n)});
  }
  ::close(fd);
  return bitrate;
}

}  // namespace pdr::can
