#include "daemon/transport/lcm_transport.h"

#include <poll.h>
#include <sys/eventfd.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace deltamap::daemon {

core::Result<std::unique_ptr<LcmTransport>> LcmTransport::create(
    ::lcm::LCM* lcm, const std::vector<std::string>& channels) {
  if (lcm == nullptr || !lcm->good()) {
    return core::Status(core::StatusCode::kUnavailable, "LCM instance not initialised");
  }
  std::unique_ptr<LcmTransport> t(new LcmTransport(lcm));
  if (t->wake_fd_ < 0) {
    return core::Status(core::StatusCode::kUnavailable,
                        std::string("eventfd: ") + std::strerror(errno));
  }
  for (const std::string& channel : channels) {
    if (channel.empty() || channel.size() >= kChannelNameBytes) {
      return core::invalidArgument("LCM channel name '" + channel + "' is empty or too long");
    }
    lcm_subscription_t* s =
        lcm_subscribe(lcm->getUnderlyingLCM(), channel.c_str(), &LcmTransport::onMessage, t.get());
    if (s == nullptr) {
      return core::Status(core::StatusCode::kUnavailable, "cannot subscribe to " + channel);
    }
    t->subscriptions_.push_back(s);
  }
  t->thread_ = std::thread([raw = t.get()] { raw->run(); });
  return t;
}

LcmTransport::LcmTransport(::lcm::LCM* lcm)
    : lcm_(lcm),
      wake_fd_(::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC)),
      inbound_(std::make_unique<InboundRing>()),
      outbound_(std::make_unique<OutboundRing>()) {}

LcmTransport::~LcmTransport() {
  stop();
  for (lcm_subscription_t* s : subscriptions_) lcm_unsubscribe(lcm_->getUnderlyingLCM(), s);
  if (wake_fd_ >= 0) ::close(wake_fd_);
}

void LcmTransport::stop() {
  stop_.store(true);
  if (wake_fd_ >= 0) {
    const std::uint64_t one = 1;
    [[maybe_unused]] const ssize_t w = ::write(wake_fd_, &one, sizeof(one));
  }
  if (thread_.joinable()) thread_.join();
}

void LcmTransport::onMessage(const lcm_recv_buf_t* rbuf, const char* channel, void* user) {
  static_cast<LcmTransport*>(user)->handle(rbuf, channel);
}

void LcmTransport::handle(const lcm_recv_buf_t* rbuf, const char* channel) {
  received_.fetch_add(1, std::memory_order_relaxed);
  const std::size_t name_length = ::strnlen(channel, kChannelNameBytes);
  if (rbuf->data_size > kMaxInboundBytes || name_length >= kChannelNameBytes) {
    oversized_in_.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  std::memcpy(scratch_in_.channel, channel, name_length + 1);
  scratch_in_.size = static_cast<std::uint16_t>(rbuf->data_size);
  std::memcpy(scratch_in_.data, rbuf->data, rbuf->data_size);
  inbound_->push(scratch_in_);  // a full ring counts the drop itself
}

bool LcmTransport::publish(const char* channel, const std::uint8_t* data, std::size_t size) {
  const std::size_t name_length = ::strnlen(channel, kChannelNameBytes);
  if (size > kMaxOutboundBytes || name_length >= kChannelNameBytes) {
    oversized_out_.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  std::memcpy(scratch_out_.channel, channel, name_length + 1);
  scratch_out_.size = static_cast<std::uint16_t>(size);
  std::memcpy(scratch_out_.data, data, size);
  if (!outbound_->push(scratch_out_)) return false;
  const std::uint64_t one = 1;
  [[maybe_unused]] const ssize_t w = ::write(wake_fd_, &one, sizeof(one));
  return true;
}

void LcmTransport::drainOutbound() {
  while (outbound_->pop(&draining_)) {
    if (lcm_publish(lcm_->getUnderlyingLCM(), draining_.channel, draining_.data, draining_.size) ==
        0) {
      published_.fetch_add(1, std::memory_order_relaxed);
    } else {
      publish_errors_.fetch_add(1, std::memory_order_relaxed);
    }
  }
}

void LcmTransport::run() {
  pollfd fds[2];
  fds[0].fd = lcm_->getFileno();
  fds[0].events = POLLIN;
  fds[1].fd = wake_fd_;
  fds[1].events = POLLIN;
  while (!stop_.load()) {
    fds[0].revents = fds[1].revents = 0;
    const int r = ::poll(fds, 2, 50);
    if (r < 0 && errno != EINTR) {
      handle_errors_.fetch_add(1, std::memory_order_relaxed);
      ::usleep(10000);
      continue;
    }
    if (fds[1].revents & POLLIN) {
      std::uint64_t count = 0;
      [[maybe_unused]] const ssize_t n = ::read(wake_fd_, &count, sizeof(count));
    }
    drainOutbound();
    if (fds[0].revents & POLLIN) {
      if (lcm_->handleTimeout(0) < 0) handle_errors_.fetch_add(1, std::memory_order_relaxed);
    }
  }
  drainOutbound();  // what the loop queued before stopping still goes out
}

TransportStats LcmTransport::stats() const {
  TransportStats s;
  s.received = received_.load(std::memory_order_relaxed);
  s.inbound_dropped = inbound_->dropped();
  s.inbound_oversized = oversized_in_.load(std::memory_order_relaxed);
  s.published = published_.load(std::memory_order_relaxed);
  s.publish_errors = publish_errors_.load(std::memory_order_relaxed);
  s.outbound_dropped = outbound_->dropped();
  s.outbound_oversized = oversized_out_.load(std::memory_order_relaxed);
  s.handle_errors = handle_errors_.load(std::memory_order_relaxed);
  return s;
}

}  // namespace deltamap::daemon
