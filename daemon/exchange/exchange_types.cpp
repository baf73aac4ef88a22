#include "daemon/exchange/exchange_types.h"

#include <cstring>

#include "hal/lcm/channels.h"

namespace deltamap::daemon {

const char* exchangeChannelName(ExchangeChannel channel) {
  switch (channel) {
    case ExchangeChannel::kTiles:
      return hal::kChannelTiles;
    case ExchangeChannel::kDigest:
      return hal::kChannelDigest;
    case ExchangeChannel::kTileRequest:
      return hal::kChannelTileRequest;
  }
  return "";
}

const char* exchangeChannelShortName(ExchangeChannel channel) {
  switch (channel) {
    case ExchangeChannel::kTiles:
      return "tiles";
    case ExchangeChannel::kDigest:
      return "digest";
    case ExchangeChannel::kTileRequest:
      return "request";
  }
  return "";
}

bool exchangeChannelFromName(const char* name, ExchangeChannel* channel) {
  if (name == nullptr) return false;
  for (int i = 0; i < kExchangeChannelCount; ++i) {
    const auto c = static_cast<ExchangeChannel>(i);
    if (std::strcmp(name, exchangeChannelName(c)) == 0) {
      *channel = c;
      return true;
    }
  }
  return false;
}

const char* refuseReasonName(RefuseReason reason) {
  switch (reason) {
    case RefuseReason::kUnknownChannel:
      return "unknown_channel";
    case RefuseReason::kMalformed:
      return "malformed";
    case RefuseReason::kCrc:
      return "crc";
    case RefuseReason::kForeignGeometry:
      return "foreign_geometry";
    case RefuseReason::kOwnMessage:
      return "own_message";
    case RefuseReason::kDuplicateSeq:
      return "duplicate_seq";
    case RefuseReason::kOutOfOrderSeq:
      return "out_of_order_seq";
    case RefuseReason::kSenderNotTracking:
      return "not_tracking";
    case RefuseReason::kNotForUs:
      return "not_for_us";
    case RefuseReason::kRateLimited:
      return "rate_limited";
    case RefuseReason::kTooManyPeers:
      return "too_many_peers";
    case RefuseReason::kRoleIgnoresMaps:
      return "role_ignores_maps";
    case RefuseReason::kMergeFailed:
      return "merge_failed";
  }
  return "unknown";
}

}  // namespace deltamap::daemon
