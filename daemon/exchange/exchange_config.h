#pragma once

#include <string>

#include <yaml-cpp/yaml.h>

#include "core/types/status.h"
#include "daemon/config/option_reader.h"
#include "daemon/exchange/map_exchange.h"

namespace deltamap::daemon {

// Every tunable of the map exchange (config section "exchange:"), visited by an OptionReader
// (YAML -> options, with ranges) or an OptionPrinter (options -> YAML). robot_id is not here:
// the daemon takes it from its top-level robot id.
template <typename V>
void visitMapExchangeOptions(V& v, MapExchangeOptions* o) {
  v.value("max_peers", &o->max_peers, 1, 255);
  v.value("outbox_slots", &o->outbox_slots, 4, 4096);
  v.value("min_dispatch_quality", &o->min_dispatch_quality, 0.0, 1.0);
  v.value("min_sender_quality", &o->min_sender_quality, 0.0, 1.0);
  v.value("compression_level", &o->compression_level, 1, 9);
  v.value("digest_min_interval_s", &o->digest_min_interval_s, 0.01, 3600.0);
  v.value("digest_max_interval_s", &o->digest_max_interval_s, 0.01, 3600.0);
  v.value("request_interval_s", &o->request_interval_s, 0.001, 3600.0);
  v.value("request_retry_s", &o->request_retry_s, 0.001, 3600.0);
  v.value("max_request_tiles", &o->max_request_tiles, 1, 320);
  v.value("resend_tiles_per_s", &o->resend_tiles_per_s, 0.1, 1e6);
  v.value("resend_burst_tiles", &o->resend_burst_tiles, 1, 100000);
  v.value("min_request_gap_s", &o->min_request_gap_s, 0.0, 3600.0);
  v.value("disagreement_reply", &o->disagreement_reply);  // none, ties or all
  v.value("forward_peer_changes", &o->forward_peer_changes);
  v.value("restart_seq_gap", &o->restart_seq_gap, 1, 1000000);
}

// Reads an "exchange:" YAML section over the defaults (robot_id untouched); errors name the
// key path. Also validates.
core::Status readMapExchangeOptions(const YAML::Node& node, const std::string& source,
                                    MapExchangeOptions* options);
// The options as YAML text (--print-config).
std::string printMapExchangeOptions(const MapExchangeOptions& options);

}  // namespace deltamap::daemon
