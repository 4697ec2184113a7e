// Bad configs: the shipped configs mutated a few lines at a time (mutator.hpp: numbers, types, deleted
// and duplicated keys, cut lines, broken indentation, anchors and aliases, merge keys, tags, flow vs
// block, nesting 10,000 deep, long scalars, NUL and invalid UTF-8, --set texts), seeded and
// deterministic (the seed is printed; PDR_BAD_CONFIG_SEED and PDR_BAD_CONFIG_CASES change it and the
// number of in-process cases). Each mutant goes
//   - in-process through every loader (daemon, plant, scenario) and what the program builds from what
//     loads (config_cases.hpp), each case in a child process under a CPU-time budget: it must be
//     accepted or refused with a one-line ConfigError, nothing else;
//   - for a sample, through the executables `pdrd --check`, `pdr-plant --check` and `pdr-sim --check`
//     under RLIMIT_CPU: exit 0 with nothing on stderr, or exit 2 with one line — never a signal, an
//     abort, exit 1 from an unexpected exception, or a hang.
#include <sys/resource.h>

#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "config_cases.hpp"
#include "mutator.hpp"
#include "support/bounded_cases.hpp"
#include "support/child_process.hpp"

#if defined(__SANITIZE_ADDRESS__)
#define PDR_TEST_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define PDR_TEST_ASAN 1
#endif
#endif

namespace pdr::test {
namespace {

using namespace std::chrono_literals;

#ifdef PDR_TEST_ASAN
constexpr bool kAsan = true;
#else
constexpr bool kAsan = false;
#endif

// In Release a case takes about 1.5 ms and a run of an executable about 15 ms; under ASan + UBSan
// several times that: fewer cases there, thousands still.
constexpr std::uint64_t kDefaultSeed = 20141394;  // J. Process Control 24 (2014) 1394
constexpr std::size_t kInProcessCases = kAsan ? 3000 : 6000;
constexpr std::size_t kRunsPerExecutable = kAsan ? 100 : 250;
// CPU budgets, far above what a case needs (ms) and far below "forever".
constexpr double kCaseCpuS = 20.0;
constexpr rlim_t kRunCpuS = 30;

std::uint64_t env_or(const char* name, std::uint64_t fallback) {
  const char* v = std::getenv(name);
  return v && *v ? std::strtoull(v, nullptr, 0) : fallback;
}

const ConfigKind kKinds[] = {ConfigKind::Daemon, ConfigKind::Plant, ConfigKind::Scenario};

// A refusal's message: one line, "where: key ...", where is the file (with a line) or a --set.
std::string check_message(const std::string& m, const std::string& source) {
  if (m.empty()) return "an empty message";
  if (m.find('\n') != std::string::npos || m.find('\0') != std::string::npos) return "a message of several lines: " + m;
  if (m.rfind(source, 0) != 0 && m.rfind("--set ", 0) != 0) return "a message that does not start with where: " + m;
  if (m.find(": ") == std::string::npos) return "a message without 'where: key': " + m;
  return "";
}

std::string in_process_case(const std::vector<ShippedConfig>& files, std::uint64_t seed, std::size_t i) {
  const ShippedConfig& f = files[i % files.size()];
  const Mutant m = mutate(f.text, seed, i);
  std::string failures;
  for (ConfigKind kind : kKinds) {
    std::string what;
    try {
      const Outcome o = load_and_build(kind, m.text, f.path, m.overrides);
      what = !o.failure.empty() ? o.failure : o.accepted ? "" : check_message(o.message, f.path);
    } catch (const std::exception& e) {
      what = std::string("unexpected exception: ") + e.what();
    }
    if (!what.empty()) failures += std::string(failures.empty() ? "" : " | ") + to_string(kind) + " loader: " + what;
  }
  if (failures.empty()) return "";
  return f.path + " [" + m.description + "]: " + failures.substr(0, 2000);
}

// The harness's own control: every shipped file, unmutated, is accepted by its own loader and what
// its program builds (a loader that refused everything in one neat line would pass the mutation
// tests), and by its executable with exit 0 and a quiet stderr (below).
TEST(BadConfigTest, TheUnmutatedShippedConfigsAreAccepted) {
  const std::vector<ShippedConfig> files = shipped_configs();
  ASSERT_GE(files.size(), 18u);
  for (const ShippedConfig& f : files) {
    const Outcome o = load_and_build(f.kind, f.text, f.path, {});
    EXPECT_TRUE(o.accepted && o.failure.empty()) << f.path << ": " << o.message << o.failure;
  }
}

TEST(BadConfigTest, MutatedShippedConfigsAreAcceptedOrRefusedInOneLineThroughEveryLoader) {
  const std::vector<ShippedConfig> files = shipped_configs();
  ASSERT_GE(files.size(), 18u);
  const std::uint64_t seed = env_or("PDR_BAD_CONFIG_SEED", kDefaultSeed);
  const std::size_t n = env_or("PDR_BAD_CONFIG_CASES", kInProcessCases);
  std::printf("[bad config] seed %llu (PDR_BAD_CONFIG_SEED), %zu in-process cases over %zu files\n",
              static_cast<unsigned long long>(seed), n, files.size());
  const auto t0 = std::chrono::steady_clock::now();
  const BoundedRun run = run_bounded(
      n, [&](std::size_t i) { return in_process_case(files, seed, i); }, kCaseCpuS, std::size_t{4} << 30,
      [&](std::size_t i) {
        const ShippedConfig& f = files[i % files.size()];
        return f.path + " [" + mutate(f.text, seed, i).description + "]";
      });
  const ShippedConfig& slowest = files[run.max_case % files.size()];
  std::printf("[bad config] in-process: %zu cases x 3 loaders, %zu children, CPU %.1f s, wall %.1f s, slowest case "
              "%.3f s (case %zu: %s [%s])\n",
              run.cases, run.children, run.cpu_s,
              std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), run.max_case_cpu_s,
              run.max_case, slowest.path.c_str(), mutate(slowest.text, seed, run.max_case).description.c_str());
  EXPECT_EQ(run.cases, n);
  for (const std::string& f : run.failures) ADD_FAILURE() << "seed " << seed << " " << f;
}

struct Program {
  ConfigKind kind;
  std::string exe;
  std::string name;  // the prefix of its messages
  std::vector<std::string> args(const std::string& file, std::size_t i) const {
    if (kind == ConfigKind::Scenario)
      return i % 2 ? std::vector<std::string>{exe, file, "--check", "--controller", "all"}
                   : std::vector<std::string>{exe, file, "--check"};
    return {exe, "--config", file, "--check"};
  }
};

void limit_child() {
  const rlimit cpu{kRunCpuS, kRunCpuS + 5};
  ::setrlimit(RLIMIT_CPU, &cpu);
  if (!kAsan) {
    const rlimit as{std::size_t{4} << 30, std::size_t{4} << 30};
    ::setrlimit(RLIMIT_AS, &as);
  }
}

TEST(BadConfigTest, MutatedShippedConfigsGiveExitZeroOrTwoWithOneLineFromTheExecutables) {
  const std::vector<ShippedConfig> all = shipped_configs();
  const std::uint64_t seed = env_or("PDR_BAD_CONFIG_SEED", kDefaultSeed);
  const std::size_t runs = env_or("PDR_BAD_CONFIG_RUNS", kRunsPerExecutable);
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / ("pdr_bad_config_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const Program programs[] = {{ConfigKind::Daemon, PDRD_EXE, "pdrd: "},
                              {ConfigKind::Plant, PDR_PLANT_EXE, "pdr-plant: "},
                              {ConfigKind::Scenario, PDR_SIM_EXE, "pdr-sim: "}};
  std::printf("[bad config] seed %llu, %zu runs of each executable (PDR_BAD_CONFIG_RUNS)\n",
              static_cast<unsigned long long>(seed), runs);
  for (const Program& prog : programs) {
    std::vector<const ShippedConfig*> files;
    for (const ShippedConfig& f : all)
      if (f.kind == prog.kind) files.push_back(&f);
    const auto t0 = std::chrono::steady_clock::now();
    const double cpu0 = [] {
      rusage ru{};
      ::getrusage(RUSAGE_CHILDREN, &ru);
      return static_cast<double>(ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) + 1e-6 * static_cast<double>(ru.ru_utime.tv_usec + ru.ru_stime.tv_usec);
    }();
    std::size_t exit0 = 0, exit2 = 0;
    for (std::size_t j = 0; j < runs; ++j) {
      // Case numbers of their own (1e9 + ...), so the executables see other mutants than the loaders.
      const std::size_t index = 1000000000 + static_cast<std::size_t>(prog.kind) * 1000000 + j;
      const ShippedConfig& f = *files[j % files.size()];
      const Mutant m = mutate(f.text, seed, index);
      const std::filesystem::path file = dir / std::filesystem::path(f.path).filename();
      {
        std::ofstream out(file, std::ios::binary | std::ios::trunc);
        out.write(m.text.data(), static_cast<std::streamsize>(m.text.size()));
      }
      std::vector<std::string> argv = prog.args(file.string(), j);
      for (const std::string& o : m.overrides) {
        argv.push_back("--set");
        argv.push_back(o);
      }
      ChildProcess p(argv, {}, limit_child);
      const std::optional<int> status = p.wait(600s);  // a backstop only: RLIMIT_CPU bounds the run
      const std::string err = p.err();
      const std::string what = "seed " + std::to_string(seed) + " case " + std::to_string(index) + " " + prog.name +
                               f.path + " [" + m.description + "]: ";
      if (!status) {
        ADD_FAILURE() << what << "no exit within 600 s of wall time (blocked)";
      } else if (*status == 0) {
        ++exit0;
        EXPECT_EQ(err, "") << what << "exit 0 with a message";
      } else if (*status == 2) {
        ++exit2;
        const bool one_line = !err.empty() && err.back() == '\n' && err.find('\n') == err.size() - 1;
        EXPECT_TRUE(one_line && err.rfind(prog.name, 0) == 0) << what << "exit 2 without one line: " << err.substr(0, 2000);
      } else {
        ADD_FAILURE() << what << "exit " << *status << (*status == 128 + SIGXCPU ? " (RLIMIT_CPU: a hang)" : "") << ": "
                      << err.substr(0, 2000);
      }
    }
    rusage ru{};
    ::getrusage(RUSAGE_CHILDREN, &ru);
    const double cpu = static_cast<double>(ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) +
                       1e-6 * static_cast<double>(ru.ru_utime.tv_usec + ru.ru_stime.tv_usec) - cpu0;
    std::printf("[bad config] %s %zu runs: %zu exit 0, %zu exit 2; CPU %.1f s, wall %.1f s\n", prog.name.c_str(), runs,
                exit0, exit2, cpu, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    // Mutants that keep a valid config exist (a comment cut, a value within its range): some runs
    // must be accepted, as most must be refused; all-refused would mean the program refuses anything.
    EXPECT_GT(exit0, 0u) << prog.name << "accepted no mutant";
    EXPECT_GT(exit2, 0u) << prog.name << "refused no mutant";
    // And the unmutated file is accepted by the executable.
    {
      std::vector<std::string> argv = prog.args((std::filesystem::path(PDR_SOURCE_DIR) / files.front()->path).string(), 0);
      ChildProcess p(argv, {}, limit_child);
      const std::optional<int> status = p.wait(600s);
      EXPECT_EQ(status, std::optional<int>(0)) << prog.name << files.front()->path << " unmutated: " << p.err();
      EXPECT_EQ(p.err(), "") << prog.name << files.front()->path << " unmutated";
    }
  }
  std::error_code ec;
  std::filesystem::remove_all(dir, ec);
}

}  // namespace
}  // namespace pdr::test
