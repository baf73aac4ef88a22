#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "core/types/status.h"
#include "daemon/persistence/snapshot_codec.h"

namespace deltamap::daemon {

// One snapshot file in a store's folder.
struct SnapshotFile {
  std::string path;
  std::int64_t sequence = 0;
};

// A snapshot read back and verified.
struct LoadedSnapshot {
  std::string path;
  SnapshotHeader header;
  std::vector<std::uint8_t> bytes;  // the whole file (cells: decodeSnapshotCells)
};

// A folder of snapshots "snapshot-<sequence>.dmsnap". Writing is atomic and durable: the bytes
// go to a hidden temporary file that is fsync'ed, renamed into place and the folder fsync'ed,
// so a process killed at any moment (kill -9) leaves either the old set of snapshots or the
// old set plus the complete new one, never a named file that does not verify. Older snapshots
// beyond `keep` are deleted after each write.
class SnapshotStore {
 public:
  // Opens (creating it, parents included) the folder and removes temporaries that a killed
  // writer left. One-line error naming the folder.
  static core::Result<std::unique_ptr<SnapshotStore>> open(const std::string& dir, int keep);

  // Snapshot files, newest (largest sequence) first. Temporaries and other files are ignored.
  std::vector<SnapshotFile> list() const;
  // Writes one snapshot (see the class comment), then prunes. kIoError naming the file.
  core::Status write(std::int64_t sequence, const std::uint8_t* data, std::size_t size);
  // One more than the largest sequence in the folder (0 when empty).
  std::int64_t nextSequence() const;
  // Temporaries removed by open().
  int staleTemporariesRemoved() const { return stale_removed_; }
  const std::string& dir() const { return dir_; }
  // The file name of a sequence number.
  std::string pathOf(std::int64_t sequence) const;

 private:
  SnapshotStore(std::string dir, int keep) : dir_(std::move(dir)), keep_(keep) {}
  void prune();

  std::string dir_;
  int keep_;
  int stale_removed_ = 0;
};

// Reads the newest snapshot of the store that verifies (decodeSnapshotHeader), trying older
// ones when it does not; `log` gets one line per snapshot skipped (torn, corrupt, too large).
// kNotFound when no snapshot verifies.
core::Result<LoadedSnapshot> loadNewestSnapshot(const SnapshotStore& store, std::int64_t max_cells,
                                                const std::function<void(const std::string&)>& log);

// Creates a folder and its missing parents (mkdir -p).
core::Status makeFolders(const std::string& dir);

}  // namespace deltamap::daemon
