// CsvSampleWriter: the header, one row per sample with the documented columns, rows across many
// blocks (the writer thread), and errors.
#include "plant_emulator/sample_csv.hpp"

#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <system_error>
#include <vector>

namespace pdr::plant_emulator {
namespace {

std::filesystem::path temp_path(const std::string& name) {
  return std::filesystem::temp_directory_path() / ("pdr_plant_" + std::to_string(::getpid()) + "_" + name);
}

std::vector<std::string> lines_of(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::vector<std::string> out;
  for (std::string line; std::getline(in, line);) out.push_back(line);
  return out;
}

TEST(CsvSampleWriterTest, WritesTheHeaderAndOneRowPerSample) {
  const auto path = temp_path("rows.csv");
  {
    CsvSampleWriter w(path.string());
    w.record(PlantSample{0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0, true});
    w.record(PlantSample{0.001, 5.0, 50.0, -0.25, 1.234567891, 1.2346, -123456, false});
    EXPECT_EQ(w.rows(), 2u);
    w.close();
  }
  const auto lines = lines_of(path);
  ASSERT_EQ(lines.size(), 3u);
  EXPECT_EQ(lines[0], "t_s,u_applied,spool_percent,d,y_true_rad_s,y_reported_rad_s,position_counts,fail_safe");
  EXPECT_EQ(lines[1], "0,0,0,0,0,0,0,1");
  EXPECT_EQ(lines[2], "0.001,5,50,-0.25,1.23456789,1.2346,-123456,0");
  std::filesystem::remove(path);
}

TEST(CsvSampleWriterTest, RowsAcrossManyBlocksComeOutCompleteAndInOrder) {
  // Far more rows than the block pool holds: the writer thread writes blocks while rows are
  // recorded; none is lost, duplicated or reordered, whatever the threads' timing.
  const auto path = temp_path("blocks.csv");
  constexpr int kRows = 200000;  // about 40 blocks
  {
    CsvSampleWriter w(path.string());
    for (int i = 0; i < kRows; ++i) w.record(PlantSample{i * 1e-3, 0.0, 0.0, 0.0, 0.0, 0.0, i, false});
    EXPECT_EQ(w.rows(), static_cast<std::size_t>(kRows));
    w.close();
  }
  const auto lines = lines_of(path);
  ASSERT_EQ(lines.size(), static_cast<std::size_t>(kRows) + 1);
  for (int i = 0; i < kRows; ++i) {
    const std::string& l = lines[static_cast<std::size_t>(i) + 1];
    ASSERT_EQ(l.substr(l.rfind(',', l.size() - 3) + 1), std::to_string(i) + ",0") << "row " << i;
  }
  std::filesystem::remove(path);
}

TEST(CsvSampleWriterTest, DestructorWithoutCloseWritesEverything) {
  const auto path = temp_path("dtor.csv");
  {
    CsvSampleWriter w(path.string());
    w.record(PlantSample{0.5, 1.0, 10.0, 0.0, 0.0, 0.0, 7, false});
  }
  const auto lines = lines_of(path);
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_EQ(lines[1], "0.5,1,10,0,0,0,7,0");
  std::filesystem::remove(path);
}

TEST(CsvSampleWriterTest, ThrowsWhenTheFileCannotBeOpened) {
  EXPECT_THROW(CsvSampleWriter("/nonexistent-dir/x.csv"), std::system_error);
}

TEST(CsvSampleWriterTest, ReportsAWriteErrorOnClose) {
  ASSERT_TRUE(std::filesystem::exists("/dev/full")) << "Linux has /dev/full: writes to it fail with ENOSPC";
  CsvSampleWriter w("/dev/full");
  for (int i = 0; i < 100000; ++i) w.record(PlantSample{});
  EXPECT_THROW(w.close(), std::system_error);
}

}  // namespace
}  // namespace pdr::plant_emulator
