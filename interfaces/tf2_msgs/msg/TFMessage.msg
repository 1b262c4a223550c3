# A batch of transforms, each from header.frame_id (parent) to child_frame_id, as tf2
# broadcasters send them on /tf and /tf_static.
geometry_msgs/TransformStamped[] transforms
