# egonav with the plugin's predictor (egonav_bearing) instead of map-poses.
preset: egonav
prediction:
  predictor: bearing
