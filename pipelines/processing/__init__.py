"""Raw recordings -> processed trials: filtering, calibration and scaling, inverse kinematics and
dynamics, muscle-tendon kinematics, one crank cycle on the collocation grid.

Every setting is in `pipelines.processing.pipeline_settings`."""
