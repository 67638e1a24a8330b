#include "rectify_scenario/data_path.hpp"

#include <cstdlib>
#include <filesystem>
#include <system_error>

namespace rectify {

namespace fs = std::filesystem;

namespace {

bool file_exists(const fs::path& p) {
  std::error_code ec;
  return fs::exists(p, ec);
}

}  // namespace

std::string executable_path() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  return ec ? std::string() : exe.string();
}

DataRoots data_roots() {
  DataRoots r;
  if (const char* dir = std::getenv("RECTIFY_DATA_DIR"); dir && *dir) r.data_dir = dir;
  const std::string exe = executable_path();
  if (!exe.empty()) r.install_dir = (fs::path(exe).parent_path().parent_path() / "share" / "rectify").string();
#ifdef RECTIFY_SOURCE_DIR
  r.source_dir = RECTIFY_SOURCE_DIR;
#endif
  return r;
}

std::string data_path(const std::string& path, const DataRoots& roots) {
  if (path.empty() || fs::path(path).is_absolute()) return path;
  if (roots.data_dir) return (fs::path(*roots.data_dir) / path).string();
  for (const std::string* root : {&roots.install_dir, &roots.source_dir}) {
    if (root->empty()) continue;
    const fs::path candidate = fs::path(*root) / path;
    if (file_exists(candidate)) return candidate.string();
  }
  return path;
}

std::string data_path(const std::string& path) { return data_path(path, data_roots()); }

}  // namespace rectify
