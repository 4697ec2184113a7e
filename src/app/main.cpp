// pdrd: the real-time control daemon. See README.md and docs/architecture.md.
//
//   pdrd --config FILE [--set key=value]... [--check] [--stats-json FILE] [--trace FILE]
//        [--trace-every N] [--duration-s S] [--log-level LEVEL]
//
// Exit status: 0 clean stop (or --check passed); 2 bad command line or, with --check, an invalid
// config; 78 (EX_CONFIG) an invalid config when starting, so systemd does not restart into it
// (RestartPreventExitStatus=78); 1 any other start-up or runtime failure.
#include <spdlog/spdlog.h>

#include <charconv>
#include <csignal>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>
#include <string_view>
#include <vector>

#include "app/daemon.hpp"
#include "config/daemon_config.hpp"

namespace {

constexpr int kExitUsage = 2;
constexpr int kExitConfig = 78;

void usage(std::FILE* to) {
  std::fprintf(to,
               "usage: pdrd --config FILE [--set key=value]... [--check] [--stats-json FILE]\n"
               "            [--trace FILE] [--trace-every N] [--duration-s S] [--log-level trace|debug|info|warn|error]\n"
               "  --check        validate the config (and the controller design) and exit: 0 valid, 2 invalid\n"
               "  --stats-json   write loop statistics at exit (cycles, overruns, latency and execution-time\n"
               "                 percentiles, page faults, faults, frames rx/tx/rejected)\n"
               "  --trace        write every N-th cycle record as CSV (t_s, r, y, u, spool_percent, e, ...)\n"
               "  --duration-s   stop after S seconds of loop time (tests, demos); default: until SIGTERM\n"
               "  SIGTERM/SIGINT stop (safe valve command sent); SIGHUP reloads controller.tau_s / controller.q\n");
}

bool parse_number(std::string_view s, double& out) {
  const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return ec == std::errc() && p == s.data() + s.size() && std::isfinite(out);
}

}  // namespace

int main(int argc, char** argv) {
  std::string config_path, log_level = "info";
  bool check = false;
  pdr::app::RunOptions opt;
  const std::vector<std::string> args(argv + 1, argv + argc);
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    auto value = [&](const char* name) -> const std::string& {
      if (i + 1 >= args.size()) {
        std::fprintf(stderr, "pdrd: %s needs a value\n", name);
        std::exit(kExitUsage);
      }
      return args[++i];
    };
    if (a == "--config") config_path = value("--config");
    else if (a == "--set") opt.overrides.push_back(value("--set"));
    else if (a == "--check") check = true;
    else if (a == "--stats-json") opt.stats_json = value("--stats-json");
    else if (a == "--trace") opt.trace_csv = value("--trace");
    else if (a == "--log-level") log_level = value("--log-level");
    else if (a == "--trace-every" || a == "--duration-s") {
      const std::string& v = value(a.c_str());
      double x = 0.0;
      if (!parse_number(v, x) || x < (a == "--trace-every" ? 1.0 : 0.0) ||
          (a == "--trace-every" && x != std::floor(x))) {
        std::fprintf(stderr, "pdrd: %s = %s: expected %s\n", a.c_str(), v.c_str(),
                     a == "--trace-every" ? "an integer >= 1" : "a number of seconds >= 0");
        return kExitUsage;
      }
      if (a == "--trace-every") opt.trace_every = static_cast<std::uint64_t>(x);
      else opt.duration_s = x;
    } else if (a == "--help" || a == "-h") {
      usage(stdout);
      return 0;
    } else {
      std::fprintf(stderr, "pdrd: unknown argument '%s'\n", a.c_str());
      usage(stderr);
      return kExitUsage;
    }
  }
  if (config_path.empty()) {
    std::fprintf(stderr, "pdrd: --config FILE is required\n");
    usage(stderr);
    return kExitUsage;
  }
  const auto level = spdlog::level::from_str(log_level);
  if (level == spdlog::level::off && log_level != "off") {
    std::fprintf(stderr, "pdrd: --log-level %s: expected trace, debug, info, warn, error or off\n", log_level.c_str());
    return kExitUsage;
  }
  std::signal(SIGPIPE, SIG_IGN);  // a closed log pipe must not kill the loop
  spdlog::set_level(level);
  // Under systemd the journal stamps each line; elsewhere the log carries its own time.
  spdlog::set_pattern(std::getenv("JOURNAL_STREAM") ? "%l: %v" : "%Y-%m-%d %H:%M:%S.%e %^%l%$: %v");

  pdr::config::DaemonConfig cfg;
  try {
    cfg = pdr::config::load_daemon_config(config_path, opt.overrides);
    // The controller design is part of the config: build what a start builds (the loop with its
    // Controller and every stability check, the retuner), so --check and a start refuse alike.
    pdr::config::check_daemon_setup(cfg);
  } catch (const pdr::config::ConfigError& e) {
    std::fprintf(stderr, "pdrd: invalid config: %s\n", e.what());
    return check ? kExitUsage : kExitConfig;
  } catch (const std::exception& e) {
    // A bug in the loader (every refusal is a ConfigError): reported, not std::terminate's abort.
    std::fprintf(stderr, "pdrd: error while loading %s: %s\n", config_path.c_str(), e.what());
    return 1;
  }
  // What the periodic frames take of the bus (docs/daemon.md, "Bus load"): a refusal above 90 %.
  const pdr::can::BusLoad load = pdr::config::bus_load(cfg);
  if (load.level == pdr::can::BusLoad::Level::Refused) {
    std::fprintf(stderr, "pdrd: invalid config: %s: %s\n", config_path.c_str(), load.text().c_str());
    return check ? kExitUsage : kExitConfig;
  }
  const std::optional<pdr::config::SpeedSourceNote> speed = pdr::config::speed_source_note(cfg);
  if (check) {
    std::printf("%s: valid (%s at %g Hz, %s)\n%s: %s%s\n", config_path.c_str(),
                std::string(pdr::control::to_string(cfg.controller.kind)).c_str(), cfg.rate_hz,
                pdr::can::describe(cfg.bus).c_str(), config_path.c_str(),
                load.level == pdr::can::BusLoad::Level::Warning ? "warning: " : "", load.text().c_str());
    if (speed) std::printf("%s: %s%s\n", config_path.c_str(), speed->warning ? "warning: " : "", speed->text.c_str());
    return 0;
  }
  if (load.level == pdr::can::BusLoad::Level::Warning) spdlog::warn("pdrd: {}", load.text());
  else spdlog::info("pdrd: {}", load.text());
  if (speed && speed->warning) spdlog::warn("pdrd: {}", speed->text);
  else if (speed) spdlog::info("pdrd: {}", speed->text);
  try {
    return pdr::app::run_daemon(cfg, opt);
  } catch (const std::invalid_argument& e) {
    spdlog::critical("pdrd: {}: {}", config_path, e.what());
    return kExitConfig;
  } catch (const std::exception& e) {
    spdlog::critical("pdrd: {}", e.what());
    return 1;
  }
}
