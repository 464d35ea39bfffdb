# The default training graph: the simulated head, the four aec nodes and the recorder.
# aec-launch ros_ws/graphs/train_head.yaml [--composed] [--set node.param=value ...]
# Node keys are the nodes' own names (required by --composed). The recorder starts first so it
# is discovering topics before the head publishes frame 0; the head starts last.
graph: train_head
params_file: ../src/aec_nodes/params/train_head.yaml
nodes:
  recorder:
    module: aec_nodes.tools.recorder
    class: Recorder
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
  sim_head:
    module: sim_head.head_node
    class: HeadNode
