scan_store:
  capacity: 400
  min_travel_m: 0.2
accept_peer_maps: false
