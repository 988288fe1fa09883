# Scenario: a floating Schunk WSG 50 gripper and one welded object (topo_drake.scene.HandScene).
# `directives` are Drake model directives (pydrake.multibody.parsing.LoadModelDirectivesFromString);
# package://drake_models/ is Drake's own model package (a local copy when TOPO_DRAKE_DRAKE_MODELS is set).
scenario:
  name: wsg
  hand: wsg                  # topo_drake.hands registry name
  hand_model_instance: hand  # model instance added by the directives below (its palm floats)
  directives:
  - add_model:
      name: hand
      file: package://drake_models/wsg_50_description/sdf/schunk_wsg_50_with_tip.sdf
  world: {}                  # nothing else in the world: the object is welded to the world frame
  object:
    weld_to: world
    collision: convex_decomposition   # V-HACD pieces; a Mesh would act as its convex hull
    vhacd:
      maxConvexHulls: 64     # 2 mm agreement with the mesh distance; fewer pieces, cheaper queries
      resolution: 400000
      minimumVolumePercentErrorAllowed: 0.5
      maxNumVerticesPerCH: 64
  signed_distance:
    max_distance: 0.01       # collision potential support (paper Sec. III-C: 1 cm)
  controller:                # topo_drake.control: gains and limits (ControllerParams), stop rule (StopRule)
    params:
      delta: 0.8             # winding goal increment, paper Eq. 5
      period: 0.01           # s of simulated time per control iteration
      gain_winding: 2.0      # K for w_j (diff-IK task velocity V = K e)
      gain_plane: 4.0        # K for d
      gain_collision: 4.0    # K for c
      gain_approach: 4.0     # K for r
      max_speed: 1.0         # m/s, palm
      max_angular_speed: 3.0 # rad/s, palm
      max_finger_speed: 0.42 # m/s, u (the opening)
      alpha: 0.003           # Jacobian-transpose step, paper Eq. 4
      lever: 0.05            # m, Jacobian-transpose metric
      clearance: 0.0015      # m, safety filter
      damping: 0.5
    stop_rule:
      window: 200            # paper: stop when the windings gain nothing in 200 iterations
      min_gain: 0.01         # turns
      max_iterations: 1500
      stuck_iterations: 25
      max_penetration: 0.001 # m
  planner:                   # topo_drake.planning.rrt_approach options (approach "rrt")
    planner: rrtconnect      # rrtconnect | rrt | rrtstar
    time_budget: 2.0         # s per query
    clearance: 0.005         # m between the open hand and the object
