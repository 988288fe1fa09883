# The robot cell of `topo-drake pick` (topo_drake.cell): a KUKA LBR iiwa 14 with the Barrett
# hand on its flange, a table, one object, three depth cameras. Read with Drake's
# yaml_load_typed into topo_drake.cell.scenario.CellScenario; every key has a default there.
# Every other cell scenario file is read over this one: it states only what it changes.
scenario:
  name: cell
  directives:
  # The iiwa from Drake's own model package; the primitive-collision variant (cylinders and
  # spheres, convex meshes for links 6 and 7) keeps the planner's collision checks cheap.
  - add_model:
      name: iiwa
      file: package://drake_models/iiwa_description/urdf/iiwa14_primitive_collision.urdf
  - add_weld: {parent: world, child: iiwa::base}
  # The table: its top face is the plane z = 0 of the world, 0.25-1.05 m in front of the iiwa.
  - add_model:
      name: table
      file: package://topo_drake_models/cell/table.sdf
  - add_weld:
      parent: world
      child: table::table_top
      X_PC:
        translation: [0.65, 0.0, 0.0]
  # The hand on the flange (a cell for another hand changes only this list and the
  # hand names below: see cell_wsg.yaml).
  hand_mount:
  # The adapter: the hand's palm frame P is 6 cm along link 7's z axis (the 4.5 cm flange of
  # the iiwa 14 plus a 1.5 cm adapter plate), its z axis (the approach axis) along the
  # flange's, turned 90 degrees about it so that the fingers close across the wrist's
  # pitch plane.
  - add_frame:
      name: hand_adapter
      X_PF:
        base_frame: iiwa::iiwa_link_7
        translation: [0.0, 0.0, 0.06]
        rotation: !Rpy {deg: [0.0, 0.0, 90.0]}
  - add_model:
      name: hand
      file: package://topo_drake_models/barrett_hand/barrett_hand.sdf
  - add_weld: {parent: hand_adapter, child: hand::palm}
  robot: iiwa
  hand_instance: hand
  hand: barrett
  table: table
  table_top_frame: table::table_top
  hand_scenario: barrett
  home: [0.0, 0.0, 0.0, -2.0, 0.0, 1.2, 0.0]
  plant_config:
    time_step: 0.002
    discrete_contact_approximation: sap
    contact_model: point
  cameras:
  # RgbdSensors looking at the object area from the far side and both flanks (the first is
  # the default single view; --views 2 or 3 fuses the next ones). The flank cameras are the
  # first one (the anchor &camera, merged with <<) but for their names and poses.
  - &camera
    name: camera_far
    width: 640
    height: 480
    focal: !FovDegrees {y: 45.0}
    z_near: 0.05
    z_far: 3.0
    depth: true
    rgb: false
    renderer_name: vtk
    renderer_class: !RenderEngineVtkParams {}
    X_PB:
      translation: [1.15, 0.0, 0.55]
      rotation: !Rpy {deg: [-132.27, 0.0, 90.0]}
  - <<: *camera
    name: camera_right
    X_PB:
      translation: [0.65, -0.55, 0.55]
      rotation: !Rpy {deg: [-132.16, 0.0, 5.19]}
  - <<: *camera
    name: camera_left
    X_PB:
      translation: [0.65, 0.55, 0.55]
      rotation: !Rpy {deg: [-132.16, 0.0, 174.81]}
