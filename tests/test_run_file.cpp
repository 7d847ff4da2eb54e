// HDF5 run file writer/reader (io/run_file.*): round trip, layout details, XDMF sidecar,
// atomic replacement and error reporting. Set REGIMEMAP_TEST_RUN_FILE=/some/file.h5 to keep a
// copy of the sample file for tests/check_run_file.py.
#include <gtest/gtest.h>
#include <hdf5.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <stdexcept>
#include <string>

#include "io/run_file.hpp"

namespace regimemap::io {
namespace {

namespace fs = std::filesystem;

engine::RunResult sample_result() {
  engine::RunResult r;
  engine::RunSummary& s = r.summary;
  s.params.particles = 5;
  s.params.seed = 42;
  s.params.law = "hertz";
  s.params.exponent = 1.5;
  s.engine_version = "0.1.0+test";
  s.status = "converged";
  s.reason = "standard errors below target";
  s.strain = 41.5;
  s.transient_strain = 6.0;
  s.steps = 123456;
  s.stress = {1.25, 2.5, 1.75, 0.75, 0.7};
  s.stress_se = {0.01, 0.02, 0.015, 0.005, 0.006};
  s.stress_ratio = 0.3;
  s.coordination = 3.9;
  s.contact_time_ratio = 0.8;

  r.series.columns = {{"strain", {0.0, 0.5, 1.0, 1.5}},
                      {"stress_yy", {2.4, 2.6, 2.5, 1.0 / 3.0}},
                      {"coordination", {3.8, 3.9, 4.0, 4.1}}};
  r.series.steady_start_row = 2;

  engine::Snapshot& f = r.final_state;
  for (int i = 0; i < 5; ++i) {
    const double d = i;
    f.pos.push_back({0.1 * d, -0.2 * d, 0.3 * d + 1e-17});
    f.vel.push_back({d, 2 * d, 3 * d});
    f.omega.push_back({-d, 0.5, d * d});
    f.diameter.push_back(1.0 + 0.01 * d);
    f.id.push_back(10 + i);
  }
  f.box.lx = 4.0;
  f.box.ly = 5.0;
  f.box.lz = 6.0;
  f.box.tilt = 0.3;
  f.time = 12.5;
  return r;
}

const std::string kSummaryJson =
    R"({"engine_version":"0.1.0+test","status":"converged","stress":{"yy":2.5}})";
const std::string kParamsJson = R"({"law":"hertz","mu":0.5,"particles":5,"seed":42})";

class RunFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(::testing::TempDir()) /
           ("run_file_" +
            std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string file(const std::string& name) const { return (dir_ / name).string(); }

  fs::path dir_;
};

// HDF5 identifiers of any kind still open in the process (all must be closed after each call).
ssize_t open_hdf5_objects() {
  return H5Fget_obj_count(H5F_OBJ_ALL, H5F_OBJ_ALL);
}

std::string slurp(const std::string& p) {
  std::ifstream in(p);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

TEST_F(RunFileTest, RoundTripsExactly) {
  const auto r = sample_result();
  const std::string path = file("run.h5");
  write_run_file(path, r, kSummaryJson, kParamsJson);
  std::cout << "wrote " << path << "\n";

  const RunFileContents got = read_run_file(path);
  EXPECT_EQ(got.summary_json, kSummaryJson);
  EXPECT_EQ(got.params_json, kParamsJson);
  EXPECT_EQ(got.series_names,
            (std::vector<std::string>{"strain", "stress_yy", "coordination"}));  // written order
  ASSERT_EQ(got.series.size(), 3u);
  for (const auto& [name, values] : r.series.columns)
    EXPECT_EQ(got.series.at(name), values) << name;
  EXPECT_EQ(got.steady_start_row, 2);
  EXPECT_EQ(got.particles, 5);
  ASSERT_EQ(got.position_xyz.size(), 15u);
  for (int i = 0; i < 5; ++i) {
    EXPECT_EQ(got.position_xyz[3 * i + 0], r.final_state.pos[i].x);
    EXPECT_EQ(got.position_xyz[3 * i + 1], r.final_state.pos[i].y);
    EXPECT_EQ(got.position_xyz[3 * i + 2], r.final_state.pos[i].z);
  }
  EXPECT_FALSE(fs::exists(path + ".tmp"));
  EXPECT_FALSE(fs::exists(path + ".xdmf.tmp"));
  EXPECT_EQ(open_hdf5_objects(), 0);

  if (const char* keep = std::getenv("REGIMEMAP_TEST_RUN_FILE"); keep != nullptr && *keep) {
    write_run_file(keep, r, kSummaryJson, kParamsJson);
    std::cout << "kept a copy at " << keep << "\n";
  }
}

// The box and /summary as stored, read with the plain C API (independent of read_run_file).
TEST_F(RunFileTest, StoresShearedBoxAndSummaryNumbers) {
  const auto r = sample_result();
  const std::string path = file("run.h5");
  write_run_file(path, r, kSummaryJson, kParamsJson);

  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  double edges[9] = {};
  const hid_t e = H5Dopen2(f, "/particles/all/box/edges", H5P_DEFAULT);
  ASSERT_GE(e, 0);
  EXPECT_GE(H5Dread(e, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, edges), 0);
  H5Dclose(e);
  const double want[9] = {4.0, 0, 0, 0.3, 5.0, 0, 0, 0, 6.0};  // rows a, b (tilted), c
  for (int i = 0; i < 9; ++i) EXPECT_EQ(edges[i], want[i]) << i;

  double offset = 0;
  const hid_t a =
      H5Aopen_by_name(f, "/particles/all/box", "lees_edwards_offset", H5P_DEFAULT, H5P_DEFAULT);
  ASSERT_GE(a, 0);
  EXPECT_GE(H5Aread(a, H5T_NATIVE_DOUBLE, &offset), 0);
  H5Aclose(a);
  EXPECT_EQ(offset, 0.3);

  int version[2] = {};
  const hid_t v = H5Aopen_by_name(f, "/h5md", "version", H5P_DEFAULT, H5P_DEFAULT);
  ASSERT_GE(v, 0);
  EXPECT_GE(H5Aread(v, H5T_NATIVE_INT, version), 0);
  H5Aclose(v);
  EXPECT_EQ(version[0], 1);
  EXPECT_EQ(version[1], 1);

  double yy_se = 0;
  const hid_t d = H5Dopen2(f, "/summary/stress_yy_se", H5P_DEFAULT);
  ASSERT_GE(d, 0);
  EXPECT_GE(H5Dread(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, &yy_se), 0);
  H5Dclose(d);
  EXPECT_EQ(yy_se, 0.02);

  int ids[5] = {};
  const hid_t id = H5Dopen2(f, "/particles/all/id/value", H5P_DEFAULT);
  ASSERT_GE(id, 0);
  EXPECT_GE(H5Dread(id, H5T_NATIVE_INT, H5S_ALL, H5S_ALL, H5P_DEFAULT, ids), 0);
  H5Dclose(id);
  EXPECT_EQ(ids[4], 14);
  EXPECT_GE(H5Fclose(f), 0);
}

TEST_F(RunFileTest, WritesXdmfSidecarByBasename) {
  const std::string path = file("run.h5");
  write_run_file(path, sample_result(), kSummaryJson, kParamsJson);
  ASSERT_TRUE(fs::exists(path + ".xdmf"));
  const std::string x = slurp(path + ".xdmf");
  EXPECT_NE(x.find("Version=\"3.0\""), std::string::npos);
  EXPECT_NE(x.find("TopologyType=\"Polyvertex\" NumberOfElements=\"5\""), std::string::npos);
  EXPECT_NE(x.find("GeometryType=\"XYZ\""), std::string::npos);
  EXPECT_NE(x.find("Dimensions=\"5 3\""), std::string::npos);
  EXPECT_NE(x.find("0 0 0 1 1 1 1 5 3"), std::string::npos);
  for (const char* element : {"position", "velocity", "angular_velocity", "diameter", "id"})
    EXPECT_NE(x.find(std::string(">run.h5:/particles/all/") + element + "/value<"),
              std::string::npos)
        << element;
  EXPECT_EQ(x.find(dir_.string()), std::string::npos) << "sidecar must not hold the directory";
}

TEST_F(RunFileTest, ReplacesAnExistingFile) {
  const std::string path = file("run.h5");
  auto r = sample_result();
  write_run_file(path, r, kSummaryJson, kParamsJson);
  r.series.columns = {{"strain", {7.0}}};
  r.series.steady_start_row = 0;
  write_run_file(path, r, "{}", "{}");
  const auto got = read_run_file(path);
  EXPECT_EQ(got.summary_json, "{}");
  EXPECT_EQ(got.series_names, std::vector<std::string>{"strain"});
  EXPECT_EQ(got.series.at("strain"), std::vector<double>{7.0});
}

TEST_F(RunFileTest, WritesAFailedRunWithoutParticlesOrSamples) {
  engine::RunResult r;
  r.summary.status = "failed";
  r.summary.reason = "";
  const std::string path = file("failed.h5");
  write_run_file(path, r, R"({"status":"failed"})", "{}");
  const auto got = read_run_file(path);
  EXPECT_EQ(got.particles, 0);
  EXPECT_TRUE(got.position_xyz.empty());
  EXPECT_TRUE(got.series_names.empty());
  EXPECT_EQ(got.summary_json, R"({"status":"failed"})");
}

TEST_F(RunFileTest, WritingIntoMissingDirectoryThrowsWithPath) {
  const std::string path = file("no/such/dir/run.h5");
  try {
    write_run_file(path, sample_result(), kSummaryJson, kParamsJson);
    FAIL() << "expected std::runtime_error";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(path), std::string::npos) << what;
    EXPECT_NE(what.find("H5Fcreate"), std::string::npos) << what;
  }
  EXPECT_FALSE(fs::exists(path + ".tmp"));
  EXPECT_EQ(open_hdf5_objects(), 0);
}

TEST_F(RunFileTest, RejectsInconsistentSnapshotBeforeTouchingDisk) {
  auto r = sample_result();
  r.final_state.vel.pop_back();
  const std::string path = file("run.h5");
  EXPECT_THROW(write_run_file(path, r, kSummaryJson, kParamsJson), std::runtime_error);
  EXPECT_FALSE(fs::exists(path));
  EXPECT_FALSE(fs::exists(path + ".tmp"));
}

TEST_F(RunFileTest, RejectsColumnNameWithSlash) {
  auto r = sample_result();
  r.series.columns.push_back({"a/b", {1, 2, 3, 4}});
  EXPECT_THROW(write_run_file(file("run.h5"), r, kSummaryJson, kParamsJson), std::runtime_error);
}

TEST_F(RunFileTest, ReadingMissingOrForeignFileThrowsWithPath) {
  const std::string missing = file("missing.h5");
  try {
    read_run_file(missing);
    FAIL() << "expected std::runtime_error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(missing), std::string::npos) << e.what();
  }
  const std::string text = file("not_hdf5.h5");
  std::ofstream(text) << "plain text";
  EXPECT_THROW(read_run_file(text), std::runtime_error);
  EXPECT_EQ(open_hdf5_objects(), 0);
}

// A file missing part of the layout: the reader fails naming what, and leaks no handle.
TEST_F(RunFileTest, ReadingIncompleteFileThrowsAndClosesHandles) {
  const std::string path = file("partial.h5");
  const hid_t f = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  const hid_t g = H5Gcreate2(f, "summary", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  H5Gclose(g);
  H5Fclose(f);
  try {
    read_run_file(path);
    FAIL() << "expected std::runtime_error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("H5Aopen"), std::string::npos) << e.what();
  }
  EXPECT_EQ(open_hdf5_objects(), 0);
}

}  // namespace
}  // namespace regimemap::io
