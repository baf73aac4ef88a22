image: "/abs/dir/map.png"
resolution: 0.1
origin: [1, 2, 0.5]
negate: 1
occupied_thresh: 0.9
free_thresh: 0.1
mode: scale
