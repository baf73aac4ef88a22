name: walls
width_m: 10
height_m: 10
walls:
  - {from: [0, 5], to: [6, 5], thickness_m: 0.3}
  - {from: [8, 0], to: [8, 9]}
rects:
  - [2, 2, 1, 0.5]
slots:
  - [4, 7, 1, 1]
  - [6, 7, 1.5, 1]
