# The learners only (no simulator, no recorder): for a real stereo head, or any head that
# publishes the README topics. aec-launch ros_ws/graphs/learners.yaml
graph: learners
params_file: ../src/aec_nodes/params/train_head.yaml
nodes:
  encoder:
    module: aec_nodes.nodes.encoder_node
    class: EncoderNode
  saliency:
    module: aec_nodes.nodes.saliency_node
    class: SaliencyNode
  vergence_policy:
    module: aec_nodes.nodes.vergence_policy_node
    class: VergencePolicyNode
  saccade_scheduler:
    module: aec_nodes.nodes.saccade_scheduler_node
    class: SaccadeSchedulerNode
