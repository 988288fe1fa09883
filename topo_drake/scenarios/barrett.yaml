# A floating BarrettHand BH8-280 and one welded object (topo_drake.scenario.Scenario).
# Only what differs from the dataclass defaults is written here; `directives` are Drake model
# directives, and package://topo_drake_models/ is the package's models/ folder.
scenario:
  hand: barrett              # topo_drake.hands registry name
  hand_model_instance: hand  # the model instance the directives add (its palm floats)
  directives:
  - add_model:
      name: hand
      file: package://topo_drake_models/barrett_hand/barrett_hand.sdf
