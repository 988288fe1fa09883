# A floating Schunk WSG 50 gripper and one welded object (topo_drake.scenario.Scenario).
# Only what differs from the dataclass defaults is written here; package://drake_models/ is
# Drake's own model package (a local copy when TOPO_DRAKE_DRAKE_MODELS is set).
scenario:
  hand: wsg                  # topo_drake.hands registry name
  hand_model_instance: hand  # the model instance the directives add (its palm floats)
  directives:
  - add_model:
      name: hand
      file: package://drake_models/wsg_50_description/sdf/schunk_wsg_50_with_tip.sdf
  controller:
    max_finger_speed: 0.0    # the opening keeps its pre-shape while the palm moves (opening
                             # it raises the windings far from the bar and sends the fingers
                             # round the whole handle); auto-grasp closes it
