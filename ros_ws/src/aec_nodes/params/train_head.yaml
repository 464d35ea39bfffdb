# Parameters of the default experiment (LBAIM saccades, simulated head, lock-step), one section
# per node in ROS 2 --params-file format. Loaded by launch/train_head.launch.yaml and
# learners.launch.yaml (ros2 launch and aec-launch alike): one source for both. Sections are keyed
# "/**/<node>" so they match the node in any namespace (a bare "<node>" matches only /<node>).
# Sim time: only the recorder reads a clock (it stamps the bag with /clock's time). The four aec
# nodes never read theirs (every output carries the stamp of the frame it derives from) and the
# head is /clock's source, so they run with use_sim_time false and take no /clock message per
# frame (measured: process graph +15 %, median of 4 alternating pairs). A node that starts
# reading its clock must set use_sim_time: true here.
"/**/sim_head":
  ros__parameters:
    use_sim_time: false  # the head is the source of /clock
    renderer: fast
    seed: 0
    mode: lockstep
    frames_per_fixation: 10  # the gaze is awaited on each fixation's last frame only
    stall_timeout: 2.0
    scene_split: train
    # start_after_node: recorder is set by train_head.launch.yaml when there is a recorder:
    # frame 0 once the recorder subscribes (the bag starts at frame 0) to a topic of every node
    # below (in a graph of processes the recorder can discover one node seconds after the
    # others, and a short run's bag then lacked that node's topics entirely); relative names
    # resolve in the head's namespace (aec-launch --namespace)
    start_after_topics: [head/left/image_raw, head/command, aec/vergence_features,
                         aec/saliency_map, aec/vergence_policy, aec/fixation]
    # the nodes whose state a resumed run needs all carry these two (aec-launch --resume)
    checkpoint_dir: ""
    checkpoint_every_frames: 0
"/**/encoder":
  ros__parameters:
    use_sim_time: false
    seed: 0
    frames_per_fixation: 10
    n_saliency_features: 25
    saliency_variant: paper
    checkpoint_dir: ""
    checkpoint_every_frames: 0
"/**/saliency":
  ros__parameters:
    use_sim_time: false
    kind: lbaim
    variant: paper
    n_features: 25
    frames_per_fixation: 10
"/**/vergence_policy":
  ros__parameters:
    use_sim_time: false
    seed: 0
    frames_per_fixation: 10
    checkpoint_dir: ""
    checkpoint_every_frames: 0
"/**/saccade_scheduler":
  ros__parameters:
    use_sim_time: false
    seed: 0
    frames_per_fixation: 10
    fixations_per_scene: 30
    hold_every_frame: false  # answer the saccade frames only (sim_head.frames_per_fixation)
    checkpoint_dir: ""
    checkpoint_every_frames: 0
"/**/recorder":
  ros__parameters:
    use_sim_time: true  # bag receive times in sim time
    output: ""  # bags/train_head_<date>-<time>, a new folder each run
    output_prefix: train_head
    all: true
    exclude: "^/rosout$|^/parameter_events$|/depth$"
    discovery_period: 0.2
