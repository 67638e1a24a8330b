// rectify::data_path: the order in which a relative data path is resolved
// (absolute as given; $RECTIFY_DATA_DIR; <exe>/../share/rectify if there;
// the source tree if there; else as given), with temporary directories
// standing in for an install tree and a source tree.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>

#include "rectify_scenario/data_path.hpp"
#include "rectify_scenario/scenario.hpp"

namespace fs = std::filesystem;
using rectify::data_path;
using rectify::DataRoots;

namespace {

class DataPath : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::temp_directory_path() / ("rectify_data_path_" + std::to_string(getpid()) + "_" +
                                         ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(root_);
    install_ = root_ / "prefix" / "share" / "rectify";
    source_ = root_ / "src";
    env_ = root_ / "env";
    for (const fs::path& d : {install_, source_, env_}) fs::create_directories(d);
    if (const char* v = std::getenv("RECTIFY_DATA_DIR")) saved_env_ = v;
  }
  void TearDown() override {
    if (saved_env_)
      setenv("RECTIFY_DATA_DIR", saved_env_->c_str(), 1);
    else
      unsetenv("RECTIFY_DATA_DIR");
    fs::remove_all(root_);
  }
  static void touch(const fs::path& p) {
    fs::create_directories(p.parent_path());
    std::ofstream(p) << "x\n";
  }
  DataRoots roots() const { return DataRoots{std::nullopt, install_.string(), source_.string()}; }

  fs::path root_, install_, source_, env_;
  std::optional<std::string> saved_env_;
};

}  // namespace

TEST_F(DataPath, AbsoluteAndEmptyPathsAreTakenAsGiven) {
  DataRoots r = roots();
  r.data_dir = env_.string();
  EXPECT_EQ(data_path("/tmp/a.toml", r), "/tmp/a.toml");
  EXPECT_EQ(data_path("", r), "");
}

TEST_F(DataPath, DataDirComesFirstWhetherOrNotTheFileIsThere) {
  touch(install_ / "scenarios" / "a.toml");
  touch(source_ / "scenarios" / "a.toml");
  DataRoots r = roots();
  r.data_dir = env_.string();
  EXPECT_EQ(data_path("scenarios/a.toml", r), (env_ / "scenarios" / "a.toml").string());
  // Not there: still the data directory (the error then names it), not a silent fallback.
  EXPECT_EQ(data_path("scenarios/missing.toml", r), (env_ / "scenarios" / "missing.toml").string());
}

TEST_F(DataPath, InstallTreeBeforeSourceTree) {
  touch(install_ / "urdf" / "arm.urdf");
  touch(source_ / "urdf" / "arm.urdf");
  EXPECT_EQ(data_path("urdf/arm.urdf", roots()), (install_ / "urdf" / "arm.urdf").string());
}

TEST_F(DataPath, SourceTreeWhenTheInstallTreeHasNoSuchFile) {
  touch(source_ / "urdf" / "arm.urdf");
  EXPECT_EQ(data_path("urdf/arm.urdf", roots()), (source_ / "urdf" / "arm.urdf").string());
}

TEST_F(DataPath, AsGivenWhenNoRootHasIt) {
  EXPECT_EQ(data_path("urdf/nowhere.urdf", roots()), "urdf/nowhere.urdf");
  EXPECT_EQ(data_path("urdf/nowhere.urdf", DataRoots{}), "urdf/nowhere.urdf");
}

TEST_F(DataPath, ThisProcessReadsRectifyDataDir) {
  setenv("RECTIFY_DATA_DIR", env_.c_str(), 1);
  EXPECT_EQ(rectify::data_roots().data_dir, env_.string());
  EXPECT_EQ(data_path("scenarios/paper.toml"), (env_ / "scenarios" / "paper.toml").string());
  EXPECT_EQ(rectify::Scenario::resolve("urdf/er10l_c10.urdf"), (env_ / "urdf" / "er10l_c10.urdf").string());
  setenv("RECTIFY_DATA_DIR", "", 1);  // empty: as if unset
  EXPECT_FALSE(rectify::data_roots().data_dir.has_value());
}

TEST_F(DataPath, ThisProcessFindsTheSourceTreeFromItsBuildTree) {
  unsetenv("RECTIFY_DATA_DIR");
  const DataRoots r = rectify::data_roots();
  const fs::path exe = rectify::executable_path();
  ASSERT_FALSE(exe.empty());
  EXPECT_TRUE(fs::exists(exe));
  EXPECT_EQ(r.install_dir, (exe.parent_path().parent_path() / "share" / "rectify").string());
  EXPECT_EQ(r.source_dir, RECTIFY_SOURCE_DIR);
  // A test binary lives in the build tree, which has no share/rectify: the source tree's file.
  EXPECT_EQ(data_path("scenarios/paper.toml"), std::string(RECTIFY_SOURCE_DIR) + "/scenarios/paper.toml");
}
