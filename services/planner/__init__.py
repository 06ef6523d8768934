"""The grasp planner: the paper's steps A-H as pure-numpy functions (``pipeline.plan``), with
``io`` / ``cli`` (``grasp plan``) / ``rerun_log`` as the only wrappers that touch files or Rerun."""
