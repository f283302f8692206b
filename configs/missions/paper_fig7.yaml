# Mission written by ground_station.mission_files
home: {lat_deg: 41.4525, lon_deg: -8.291, alt_m: 240.0000000002387}
formations: [line, column, v, oblique_stepped]
items:
- {speed_mps: 2.5}
- waypoint: {lat_deg: 41.4552011, lon_deg: -8.291, alt_m: 240.0070713985771, acceptance_radius_m: 10.0}
- {formation: column}
- waypoint: {lat_deg: 41.4579021, lon_deg: -8.291, alt_m: 240.02828559074035, acceptance_radius_m: 10.0}
- {formation: v}
- waypoint: {lat_deg: 41.4606032, lon_deg: -8.291, alt_m: 240.06364257078422, acceptance_radius_m: 10.0}
- {formation: oblique_stepped}
- waypoint: {lat_deg: 41.4633043, lon_deg: -8.291, alt_m: 240.1131423303708, acceptance_radius_m: 10.0}
