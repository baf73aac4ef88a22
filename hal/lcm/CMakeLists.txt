# hal/lcm: the robot's hardware served by the simulator's world server over LCM
# (LcmLaserScanner, LcmMobileBase, LcmClock), checked decoding of every deltamap message,
# channel names, raw pre-encoded publishing, map tile batch packing and the tile codec (zlib;
# it reads the grid and time-map of core/grid), and the auction's messages as the LCM types
# (core/auction values <-> auction_call_t, bid_t, award_t, award_ack_t, goal_t).
deltamap_library(deltamap_hal_lcm
  SOURCES channels.cpp checked_decode.cpp conversions.cpp lcm_link.cpp lcm_laser_scanner.cpp
          lcm_mobile_base.cpp lcm_clock.cpp lcm_handle_thread.cpp tile_batch.cpp tile_codec.cpp
          auction_codec.cpp
  PUBLIC_DEPS deltamap_hal_interfaces deltamap_core_types deltamap_core_grid deltamap_core_auction
              deltamap_lcmtypes Threads::Threads ZLIB::ZLIB)
