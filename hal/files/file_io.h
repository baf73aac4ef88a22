#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "core/types/status.h"

namespace deltamap::hal {

// Size of a regular file in bytes; kNotFound / kIoError naming the file when it cannot be
// opened or is not a regular file.
core::Result<std::int64_t> fileSize(const std::string& path);

// Reads at most max_bytes from the start of a file (fewer if the file is shorter).
core::Result<std::string> readFilePrefix(const std::string& path, std::int64_t max_bytes);

// Reads a whole file; refuses (kOutOfRange) a file longer than max_bytes without reading it.
core::Result<std::string> readFile(const std::string& path, std::int64_t max_bytes);

// Writes a file atomically: the bytes go to a temporary file in the same folder, which is
// renamed over path only when completely written, so a failure leaves no partial file.
core::Status writeFileAtomic(const std::string& path, std::string_view bytes);

// The folder part of a path ("." when there is none), like POSIX dirname.
std::string parentFolder(const std::string& path);

// The last component of a path, like POSIX basename.
std::string baseName(const std::string& path);

}  // namespace deltamap::hal
