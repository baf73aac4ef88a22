// team_lcm_probe: a tiny LCM endpoint the harness test runs inside the namespaces.
//   team_lcm_probe send URL CHANNEL COUNT INTERVAL_US   publishes COUNT numbered datagrams
//   team_lcm_probe recv URL CHANNEL COUNT TIMEOUT_MS    prints which of COUNT numbers arrived
// "recv" prints "ready" once subscribed, then after TIMEOUT_MS of silence (or all COUNT) one line
// "received N <bitmap>" (bitmap: COUNT characters, '1' = number i arrived).
#include <lcm/lcm.h>
#include <sys/select.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>

namespace {

struct Received {
  std::string bitmap;
  int count = 0;
};

void onMessage(const lcm_recv_buf_t* rbuf, const char*, void* user) {
  auto* r = static_cast<Received*>(user);
  if (rbuf->data_size < 4) return;
  const auto* p = static_cast<const unsigned char*>(rbuf->data);
  const unsigned i = static_cast<unsigned>(p[0]) << 24 | p[1] << 16 | p[2] << 8 | p[3];
  if (i < r->bitmap.size() && r->bitmap[i] == '0') {
    r->bitmap[i] = '1';
    ++r->count;
  }
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 6) {
    std::fprintf(stderr,
                 "usage: team_lcm_probe send|recv URL CHANNEL COUNT INTERVAL_US|TIMEOUT_MS\n");
    return 2;
  }
  const std::string mode = argv[1];
  lcm_t* lcm = lcm_create(argv[2]);
  if (lcm == nullptr) {
    std::fprintf(stderr, "team_lcm_probe: cannot open %s\n", argv[2]);
    return 1;
  }
  const int count = std::atoi(argv[4]);
  const int arg = std::atoi(argv[5]);
  if (mode == "send") {
    unsigned char payload[64] = {};
    for (int i = 0; i < count; ++i) {
      payload[0] = static_cast<unsigned char>(i >> 24);
      payload[1] = static_cast<unsigned char>(i >> 16);
      payload[2] = static_cast<unsigned char>(i >> 8);
      payload[3] = static_cast<unsigned char>(i);
      if (lcm_publish(lcm, argv[3], payload, sizeof(payload)) != 0) return 1;
      std::this_thread::sleep_for(std::chrono::microseconds(arg));
    }
    lcm_destroy(lcm);
    return 0;
  }
  Received received;
  received.bitmap.assign(static_cast<std::size_t>(count), '0');
  lcm_subscribe(lcm, argv[3], &onMessage, &received);
  std::printf("ready\n");
  std::fflush(stdout);
  const int fd = lcm_get_fileno(lcm);
  while (received.count < count) {
    fd_set set;
    FD_ZERO(&set);
    FD_SET(fd, &set);
    timeval tv{arg / 1000, (arg % 1000) * 1000};
    if (select(fd + 1, &set, nullptr, nullptr, &tv) <= 0) break;  // silence: the sender is done
    lcm_handle(lcm);
  }
  std::printf("received %d %s\n", received.count, received.bitmap.c_str());
  lcm_destroy(lcm);
  return 0;
}
