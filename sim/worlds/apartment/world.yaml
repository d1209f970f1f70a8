# The built-in world: a five-room apartment, 10 m x 7 m, designed for semnav.
# yaml-language-server: $schema=../world.schema.json
# Doors are 0.9-1.2 m wide (the Pioneer-3DX needs 0.52 m). Poses: [x, y, z, yaw].
name: apartment
description: Living room, kitchen, bedroom, bathroom and study; 35 objects of 21 COCO classes.
spawn:
  pose: [2.5, 2.0, 0.0]
  regions:
    - [1.2, 0.9, 3.4, 2.9]   # living room
    - [6.4, 0.9, 6.8, 3.6]   # kitchen
    - [2.5, 4.4, 3.6, 6.6]   # bedroom
    - [5.6, 4.4, 6.6, 5.9]   # bathroom
    - [8.0, 4.5, 9.6, 5.4]   # study
rooms:
  - {name: living room, box: [0.0, 0.0, 6.0, 4.0]}
  - {name: kitchen, box: [6.0, 0.0, 10.0, 4.0]}
  - {name: bedroom, box: [0.0, 4.0, 5.0, 7.0]}
  - {name: bathroom, box: [5.0, 4.0, 7.5, 7.0]}
  - {name: study, box: [7.5, 4.0, 10.0, 7.0]}
static:
  # floors and ceiling
  - {name: floor_living, box: [6.0, 4.0, 0.02], pose: [3.0, 2.0, -0.01, 0], color: [172, 132, 92], texture: textures/wood.png, texture_scale_m: 1.5}
  - {name: floor_kitchen, box: [4.0, 4.0, 0.02], pose: [8.0, 2.0, -0.01, 0], color: [215, 215, 210], texture: textures/tiles.png, texture_scale_m: 1.2}
  - {name: floor_bedroom, box: [5.0, 3.0, 0.02], pose: [2.5, 5.5, -0.01, 0], color: [150, 112, 80], texture: textures/wood.png, texture_scale_m: 1.5}
  - {name: floor_bathroom, box: [2.5, 3.0, 0.02], pose: [6.25, 5.5, -0.01, 0], color: [185, 205, 215], texture: textures/tiles.png, texture_scale_m: 0.8}
  - {name: floor_study, box: [2.5, 3.0, 0.02], pose: [8.75, 5.5, -0.01, 0], color: [140, 150, 120], texture: textures/carpet.png, texture_scale_m: 1.0}
  - {name: ceiling, box: [10.1, 7.1, 0.02], pose: [5.0, 3.5, 2.51, 0], color: [245, 245, 242], collision: false}
  # outer walls
  - {name: wall_south, box: [10.1, 0.1, 2.5], pose: [5.0, 0.0, 1.25, 0], color: [232, 226, 214]}
  - {name: wall_north, box: [10.1, 0.1, 2.5], pose: [5.0, 7.0, 1.25, 0], color: [232, 226, 214]}
  - {name: wall_west, box: [0.1, 7.1, 2.5], pose: [0.0, 3.5, 1.25, 0], color: [225, 220, 205]}
  - {name: wall_east, box: [0.1, 7.1, 2.5], pose: [10.0, 3.5, 1.25, 0], color: [225, 220, 205]}
  # living room | kitchen, door 1.2 m at y 1.4..2.6
  - {name: wall_lk_1, box: [0.1, 1.4, 2.5], pose: [6.0, 0.7, 1.25, 0], color: [210, 222, 230]}
  - {name: wall_lk_2, box: [0.1, 1.4, 2.5], pose: [6.0, 3.3, 1.25, 0], color: [210, 222, 230]}
  - {name: lintel_lk, box: [0.1, 1.2, 0.4], pose: [6.0, 2.0, 2.3, 0], color: [210, 222, 230]}
  # y = 4 wall, doors: bedroom x 2.0..3.0, bathroom x 6.4..7.3, study x 8.3..9.3
  - {name: wall_mid_1, box: [2.0, 0.1, 2.5], pose: [1.0, 4.0, 1.25, 0], color: [236, 228, 200]}
  - {name: wall_mid_2, box: [3.4, 0.1, 2.5], pose: [4.7, 4.0, 1.25, 0], color: [236, 228, 200]}
  - {name: wall_mid_3, box: [1.0, 0.1, 2.5], pose: [7.8, 4.0, 1.25, 0], color: [236, 228, 200]}
  - {name: wall_mid_4, box: [0.7, 0.1, 2.5], pose: [9.65, 4.0, 1.25, 0], color: [236, 228, 200]}
  - {name: lintel_bedroom, box: [1.0, 0.1, 0.4], pose: [2.5, 4.0, 2.3, 0], color: [236, 228, 200]}
  - {name: lintel_bathroom, box: [0.9, 0.1, 0.4], pose: [6.85, 4.0, 2.3, 0], color: [236, 228, 200]}
  - {name: lintel_study, box: [1.0, 0.1, 0.4], pose: [8.8, 4.0, 2.3, 0], color: [236, 228, 200]}
  # bedroom | bathroom | study
  - {name: wall_bb, box: [0.1, 3.0, 2.5], pose: [5.0, 5.5, 1.25, 0], color: [200, 215, 200]}
  - {name: wall_bs, box: [0.1, 3.0, 2.5], pose: [7.5, 5.5, 1.25, 0], color: [200, 215, 200]}
  # windows, pictures and a rug (seen by the camera, no obstacle)
  - {name: window_living, box: [1.2, 0.02, 1.0], pose: [2.0, 0.06, 1.5, 0], color: [175, 205, 235], collision: false}
  - {name: window_kitchen, box: [0.02, 1.0, 0.8], pose: [9.94, 2.0, 1.6, 0], color: [175, 205, 235], collision: false}
  - {name: window_bedroom, box: [1.2, 0.02, 1.0], pose: [3.0, 6.94, 1.5, 0], color: [175, 205, 235], collision: false}
  - {name: window_study, box: [1.0, 0.02, 0.9], pose: [8.75, 6.94, 1.6, 0], color: [175, 205, 235], collision: false}
  - {name: window_bathroom, box: [0.6, 0.02, 0.5], pose: [6.25, 6.94, 1.8, 0], color: [190, 215, 235], collision: false}
  - {name: picture_west, box: [0.02, 0.7, 0.5], pose: [0.06, 1.6, 1.75, 0], color: [185, 70, 60], collision: false}
  - {name: picture_couch, box: [1.0, 0.02, 0.6], pose: [4.6, 3.94, 1.6, 0], color: [60, 120, 165], collision: false}
  - {name: picture_bedroom, box: [0.8, 0.02, 0.5], pose: [1.0, 4.06, 1.5, 0], color: [90, 150, 80], collision: false}
  - {name: rug_living, box: [2.0, 1.4, 0.01], pose: [4.6, 2.3, 0.005, 0], color: [150, 45, 55], texture: textures/carpet.png, collision: false}
  # furniture that is no COCO object
  - {name: tv_cabinet, box: [1.6, 0.45, 0.5], pose: [4.6, 0.28, 0.25, 0], color: [70, 55, 45]}
  - {name: bookshelf, box: [0.35, 1.2, 1.2], pose: [0.23, 1.6, 0.6, 0], color: [110, 80, 55]}
  - {name: kitchen_counter, box: [2.8, 0.6, 0.9], pose: [7.9, 0.35, 0.45, 0], color: [235, 235, 230]}
  - {name: nightstand, box: [0.4, 0.4, 0.5], pose: [0.3, 4.75, 0.25, 0], color: [110, 80, 55]}
objects:
  # COCO annotates every table as "dining table" (so does sim/worlds/gazebo_labels.yaml for the
  # AWS coffee tables and desks): the coffee table and the two desks are dining tables too
  - {name: coffee_table, label: dining table, shape: block, size: [1.0, 0.5, 0.4], pose: [4.6, 2.3, 0, 0], color: [125, 88, 60]}
  - {name: bedroom_desk, label: dining table, shape: block, size: [0.6, 1.2, 0.75], pose: [4.6, 6.2, 0, 0], color: [160, 120, 80]}
  - {name: study_desk, label: dining table, shape: block, size: [1.2, 0.6, 0.75], pose: [8.75, 6.6, 0, 0], color: [90, 90, 95]}
  # living room
  - {name: couch, label: couch, shape: couch, size: [0.9, 2.0, 0.85], pose: [4.6, 3.5, 0, -1.5708], color: [70, 95, 150]}
  - {name: tv, label: tv, shape: tv, size: [0.25, 1.1, 0.7], pose: [4.6, 0.28, 0.5, 1.5708], color: [35, 35, 45]}
  - {name: plant_living, label: potted plant, shape: potted_plant, size: [0.5, 0.5, 1.0], pose: [0.4, 0.4, 0, 0], color: [50, 130, 50]}
  - {name: armchair, label: chair, shape: chair, size: [0.6, 0.6, 0.9], pose: [0.5, 3.4, 0, -0.7854], color: [160, 60, 50]}
  - {name: ball, label: sports ball, shape: ball, size: [0.22, 0.22, 0.22], pose: [2.2, 1.2, 0, 0], color: [240, 120, 20]}
  - {name: clock, label: clock, shape: wall_clock, size: [0.05, 0.35, 0.35], pose: [0.075, 3.0, 1.6, 0], color: [240, 240, 235]}
  - {name: book_red, label: book, shape: block, size: [0.25, 0.05, 0.24], pose: [0.22, 1.3, 1.2, 0], color: [170, 30, 30]}
  - {name: book_blue, label: book, shape: block, size: [0.25, 0.05, 0.22], pose: [0.22, 1.4, 1.2, 0], color: [30, 50, 160]}
  # kitchen
  - {name: fridge, label: refrigerator, shape: refrigerator, size: [0.7, 0.75, 1.85], pose: [9.6, 3.5, 0, 3.1416], color: [225, 228, 232]}
  - {name: dining_table, label: dining table, shape: table, size: [1.4, 0.9, 0.75], pose: [7.8, 2.2, 0, 0], color: [150, 105, 65]}
  - {name: chair_1, label: chair, shape: chair, size: [0.45, 0.45, 0.9], pose: [7.4, 3.0, 0, -1.5708], color: [120, 85, 55]}
  - {name: chair_2, label: chair, shape: chair, size: [0.45, 0.45, 0.9], pose: [8.2, 3.0, 0, -1.5708], color: [120, 85, 55]}
  - {name: chair_3, label: chair, shape: chair, size: [0.45, 0.45, 0.9], pose: [7.4, 1.4, 0, 1.5708], color: [120, 85, 55]}
  - {name: chair_4, label: chair, shape: chair, size: [0.45, 0.45, 0.9], pose: [8.2, 1.4, 0, 1.5708], color: [120, 85, 55]}
  - {name: oven, label: oven, shape: appliance, size: [0.6, 0.6, 0.85], pose: [9.65, 0.35, 0, 1.5708], color: [190, 190, 195]}
  - {name: microwave, label: microwave, shape: appliance, size: [0.35, 0.5, 0.3], pose: [7.0, 0.35, 0.9, 1.5708], color: [60, 60, 65]}
  - {name: cup, label: cup, shape: round, size: [0.08, 0.08, 0.1], pose: [7.6, 2.3, 0.75, 0], color: [230, 230, 240]}
  - {name: bottle, label: bottle, shape: round, size: [0.07, 0.07, 0.28], pose: [8.1, 2.0, 0.75, 0], color: [40, 130, 60]}
  - {name: bowl, label: bowl, shape: round, size: [0.18, 0.18, 0.07], pose: [7.9, 2.45, 0.75, 0], color: [210, 180, 60]}
  # bedroom
  - {name: bed, label: bed, shape: bed, size: [2.0, 1.6, 0.6], pose: [1.1, 5.9, 0, 0], color: [90, 120, 170]}
  - {name: teddy, label: teddy bear, shape: teddy_bear, size: [0.25, 0.25, 0.35], pose: [1.0, 6.3, 0.33, 0], color: [150, 100, 60]}
  - {name: laptop_bedroom, label: laptop, shape: laptop, size: [0.3, 0.35, 0.25], pose: [4.6, 6.2, 0.75, 3.1416], color: [170, 170, 175]}
  - {name: desk_chair, label: chair, shape: chair, size: [0.45, 0.45, 0.9], pose: [3.95, 6.2, 0, 0], color: [40, 40, 45]}
  - {name: plant_bedroom, label: potted plant, shape: potted_plant, size: [0.4, 0.4, 0.8], pose: [4.6, 4.4, 0, 0], color: [60, 140, 60]}
  - {name: vase, label: vase, shape: round, size: [0.12, 0.12, 0.3], pose: [0.3, 4.75, 0.5, 0], color: [60, 120, 190]}
  # bathroom
  - {name: toilet, label: toilet, shape: toilet, size: [0.7, 0.4, 0.8], pose: [5.4, 6.5, 0, 0], color: [248, 248, 248]}
  - {name: sink, label: sink, shape: sink, size: [0.5, 0.6, 0.9], pose: [7.15, 6.5, 0, 3.1416], color: [245, 245, 250]}
  # study
  - {name: laptop_study, label: laptop, shape: laptop, size: [0.3, 0.35, 0.25], pose: [8.5, 6.6, 0.75, -1.5708], color: [60, 60, 65]}
  - {name: study_chair, label: chair, shape: chair, size: [0.45, 0.45, 0.9], pose: [8.75, 5.9, 0, 1.5708], color: [30, 30, 35]}
  - {name: book_study, label: book, shape: block, size: [0.2, 0.25, 0.04], pose: [9.1, 6.6, 0.75, 0.3], color: [200, 160, 40]}
  - {name: plant_study, label: potted plant, shape: potted_plant, size: [0.4, 0.4, 0.9], pose: [9.7, 4.4, 0, 0], color: [40, 110, 40]}
  - {name: suitcase, label: suitcase, shape: block, size: [0.25, 0.5, 0.7], pose: [7.8, 4.5, 0, 0], color: [120, 40, 90]}
