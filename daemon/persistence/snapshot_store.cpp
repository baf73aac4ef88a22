#include "daemon/persistence/snapshot_store.h"

#include <dirent.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>

#include "hal/files/file_io.h"

namespace deltamap::daemon {
namespace {

constexpr char kPrefix[] = "snapshot-";
constexpr char kSuffix[] = ".dmsnap";
constexpr char kTempPrefix[] = ".snapshot-";
constexpr char kTempSuffix[] = ".tmp";

bool endsWith(const std::string& s, const char* suffix) {
  const std::size_t n = std::strlen(suffix);
  return s.size() >= n && s.compare(s.size() - n, n, suffix) == 0;
}

bool startsWith(const std::string& s, const char* prefix) { return s.rfind(prefix, 0) == 0; }

// The sequence of "snapshot-<digits>.dmsnap"; false for any other name.
bool parseName(const std::string& name, std::int64_t* sequence) {
  if (!startsWith(name, kPrefix) || !endsWith(name, kSuffix)) return false;
  const std::size_t begin = sizeof(kPrefix) - 1;
  const std::size_t end = name.size() - (sizeof(kSuffix) - 1);
  if (end <= begin || end - begin > 18) return false;
  std::int64_t v = 0;
  for (std::size_t i = begin; i < end; ++i) {
    if (name[i] < '0' || name[i] > '9') return false;
    v = v * 10 + (name[i] - '0');
  }
  *sequence = v;
  return true;
}

core::Status ioError(const std::string& what, int error) {
  return core::Status(core::StatusCode::kIoError, what + ": " + std::strerror(error));
}

std::vector<std::string> folderEntries(const std::string& dir) {
  std::vector<std::string> names;
  DIR* d = ::opendir(dir.c_str());
  if (d == nullptr) return names;
  while (dirent* e = ::readdir(d)) names.emplace_back(e->d_name);
  ::closedir(d);
  return names;
}

}  // namespace

core::Status makeFolders(const std::string& dir) {
  if (dir.empty()) return core::invalidArgument("empty folder name");
  std::string partial;
  std::size_t pos = 0;
  while (pos != std::string::npos) {
    pos = dir.find('/', pos + 1);
    partial = dir.substr(0, pos);
    if (partial.empty()) continue;
    if (::mkdir(partial.c_str(), 0755) != 0 && errno != EEXIST) {
      return ioError(partial + ": cannot create folder", errno);
    }
  }
  struct stat st;
  if (::stat(dir.c_str(), &st) != 0 || !S_ISDIR(st.st_mode)) {
    return core::Status(core::StatusCode::kIoError, dir + ": not a folder");
  }
  return core::Status::ok();
}

core::Result<std::unique_ptr<SnapshotStore>> SnapshotStore::open(const std::string& dir, int keep) {
  if (keep < 1) return core::invalidArgument("snapshot store: keep must be >= 1");
  if (auto s = makeFolders(dir); !s.isOk()) return s;
  if (::access(dir.c_str(), W_OK) != 0)
    return ioError(dir + ": snapshot folder not writable", errno);
  std::unique_ptr<SnapshotStore> store(new SnapshotStore(dir, keep));
  for (const std::string& name : folderEntries(dir)) {
    if (startsWith(name, kTempPrefix) && endsWith(name, kTempSuffix)) {
      if (::unlink((dir + "/" + name).c_str()) == 0) ++store->stale_removed_;
    }
  }
  return store;
}

std::string SnapshotStore::pathOf(std::int64_t sequence) const {
  char name[64];
  std::snprintf(name, sizeof(name), "%s%016lld%s", kPrefix, static_cast<long long>(sequence),
                kSuffix);
  return dir_ + "/" + name;
}

std::vector<SnapshotFile> SnapshotStore::list() const {
  std::vector<SnapshotFile> files;
  for (const std::string& name : folderEntries(dir_)) {
    std::int64_t sequence = 0;
    if (parseName(name, &sequence)) files.push_back({dir_ + "/" + name, sequence});
  }
  std::sort(files.begin(), files.end(),
            [](const SnapshotFile& a, const SnapshotFile& b) { return a.sequence > b.sequence; });
  return files;
}

std::int64_t SnapshotStore::nextSequence() const {
  const std::vector<SnapshotFile> files = list();
  return files.empty() ? 0 : files.front().sequence + 1;
}

core::Status SnapshotStore::write(std::int64_t sequence, const std::uint8_t* data,
                                  std::size_t size) {
  const std::string final_path = pathOf(sequence);
  char temp_name[64];
  std::snprintf(temp_name, sizeof(temp_name), "%s%016lld%s", kTempPrefix,
                static_cast<long long>(sequence), kTempSuffix);
  const std::string temp_path = dir_ + "/" + temp_name;
  const int fd = ::open(temp_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return ioError(temp_path + ": cannot create", errno);
  std::size_t done = 0;
  while (done < size) {
    const ssize_t w = ::write(fd, data + done, size - done);
    if (w < 0) {
      if (errno == EINTR) continue;
      const int error = errno;
      ::close(fd);
      ::unlink(temp_path.c_str());
      return ioError(temp_path + ": write error", error);
    }
    done += static_cast<std::size_t>(w);
  }
  if (::fsync(fd) != 0) {
    const int error = errno;
    ::close(fd);
    ::unlink(temp_path.c_str());
    return ioError(temp_path + ": fsync", error);
  }
  if (::close(fd) != 0) {
    const int error = errno;
    ::unlink(temp_path.c_str());
    return ioError(temp_path + ": close", error);
  }
  if (::rename(temp_path.c_str(), final_path.c_str()) != 0) {
    const int error = errno;
    ::unlink(temp_path.c_str());
    return ioError(final_path + ": cannot rename into place", error);
  }
  // The rename is durable once the folder's entry is on disk.
  const int dir_fd = ::open(dir_.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dir_fd >= 0) {
    ::fsync(dir_fd);
    ::close(dir_fd);
  }
  prune();
  return core::Status::ok();
}

void SnapshotStore::prune() {
  const std::vector<SnapshotFile> files = list();
  for (std::size_t i = static_cast<std::size_t>(keep_); i < files.size(); ++i) {
    ::unlink(files[i].path.c_str());
  }
}

core::Result<LoadedSnapshot> loadNewestSnapshot(
    const SnapshotStore& store, std::int64_t max_cells,
    const std::function<void(const std::string&)>& log) {
  const std::int64_t max_bytes = static_cast<std::int64_t>(snapshotBytes(max_cells));
  for (const SnapshotFile& f : store.list()) {
    auto bytes = hal::readFile(f.path, max_bytes);
    if (!bytes.isOk()) {
      if (log) log("skipping snapshot " + f.path + ": " + bytes.status().message());
      continue;
    }
    LoadedSnapshot loaded;
    loaded.path = f.path;
    loaded.bytes.assign(bytes->begin(), bytes->end());
    const core::Status s =
        decodeSnapshotHeader(loaded.bytes.data(), loaded.bytes.size(), max_cells, &loaded.header);
    if (!s.isOk()) {
      if (log) log("skipping snapshot " + f.path + ": " + s.message());
      continue;
    }
    return loaded;
  }
  return core::Status(core::StatusCode::kNotFound, "no valid snapshot in " + store.dir());
}

}  // namespace deltamap::daemon
