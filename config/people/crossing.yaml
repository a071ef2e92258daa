# Tracker test scene: two people whose diagonal paths cross in front of the
# scanner (at about (1, -2)), passing within about 0.5 m of each other, then
# walk back and cross again. Scanner at (1.0, -3.5) looking along +y.
duration: 40.0
persons:
  - id: 1
    loop: true
    shirt_rgba: [0.80, 0.15, 0.15, 1.0]
    path:
      - {xy: [-1.5, -1.2]}
      - {xy: [3.5, -2.8], speed: 1.0, pause: 2.0}
      - {xy: [-1.5, -1.2], speed: 1.0, pause: 2.0}
  - id: 2
    loop: true
    gait_frequency: 0.8
    shirt_rgba: [0.20, 0.30, 0.80, 1.0]
    path:
      - {xy: [-1.5, -2.8], pause: 0.5}
      - {xy: [3.5, -1.2], speed: 0.9, pause: 1.5}
      - {xy: [-1.5, -2.8], speed: 0.9, pause: 2.5}
