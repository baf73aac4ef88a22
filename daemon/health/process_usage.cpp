#include "daemon/health/process_usage.h"

#include <fcntl.h>
#include <sys/resource.h>
#include <unistd.h>

#include <cstdlib>

namespace deltamap::daemon {

ProcessUsage readProcessUsage() {
  ProcessUsage u;
  rusage r{};
  if (::getrusage(RUSAGE_SELF, &r) == 0) {
    u.cpu_us = static_cast<std::int64_t>(r.ru_utime.tv_sec + r.ru_stime.tv_sec) * 1000000 +
               r.ru_utime.tv_usec + r.ru_stime.tv_usec;
  }
  const int fd = ::open("/proc/self/statm", O_RDONLY | O_CLOEXEC);
  if (fd >= 0) {
    char buffer[128];
    const ssize_t n = ::read(fd, buffer, sizeof(buffer) - 1);
    ::close(fd);
    if (n > 0) {
      buffer[n] = '\0';
      char* end = nullptr;
      std::strtoll(buffer, &end, 10);                             // total program size
      const long long resident = std::strtoll(end, nullptr, 10);  // resident pages
      u.rss_kb = resident * (::sysconf(_SC_PAGESIZE) / 1024);
    }
  }
  return u;
}

std::int64_t cpuPermille(const ProcessUsage& before, const ProcessUsage& after,
                         std::int64_t wall_us) {
  if (wall_us <= 0) return 0;
  const std::int64_t cpu = after.cpu_us - before.cpu_us;
  return cpu <= 0 ? 0 : cpu * 1000 / wall_us;
}

}  // namespace deltamap::daemon
