"""Active efficient coding: GASSOM encoder, natural actor-critic vergence, BAIM saliency, ROS nodes."""
