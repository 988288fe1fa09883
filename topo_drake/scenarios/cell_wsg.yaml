# The robot cell with the Schunk WSG 50 on the iiwa's flange instead of the Barrett hand. Read
# over cell.yaml (topo_drake.cell.scenario.load_cell_scenario): only the hand differs.
scenario:
  name: cell_wsg
  hand: wsg
  hand_scenario: wsg
  hand_mount:
  # The adapter: the gripper's palm frame P (the SDF's `body` link, approach axis +y, fingers
  # along x) 9.6 cm along link 7's z axis (the 4.5 cm flange, a 1.5 cm adapter plate and the
  # 3.625 cm of the gripper body behind P), P's y axis along the flange's z axis and its
  # fingers across the wrist's pitch plane (the mounting of Drake's own manipulation
  # station: roll 90, yaw 90 degrees).
  - add_frame:
      name: hand_adapter
      X_PF:
        base_frame: iiwa::iiwa_link_7
        translation: [0.0, 0.0, 0.096]
        rotation: !Rpy {deg: [90.0, 0.0, 90.0]}
  - add_model:
      name: hand
      file: package://drake_models/wsg_50_description/sdf/schunk_wsg_50_with_tip.sdf
  - add_weld: {parent: hand_adapter, child: hand::body}
