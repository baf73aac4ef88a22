static_map: maps/none.yaml
resolution_m: 0.05
slots: [[1, 1, 1, 1]]
