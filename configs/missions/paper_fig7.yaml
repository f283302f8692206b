# Mission written by ground_station.mission_files
home: {lat_deg: 41.4525, lon_deg: -8.291, alt_m: 240.0000000002387}
formations: [line, column, v, oblique_stepped]
items:
- {speed_mps: 2.5}
- waypoint: {lat_deg: 41.4547509, lon_deg: -8.291, alt_m: 240.0049106931148, acceptance_radius_m: 10.0}
- {formation: column}
- waypoint: {lat_deg: 41.457452, lon_deg: -8.291, alt_m: 240.02376775442207, acceptance_radius_m: 10.0}
- {formation: v}
- waypoint: {lat_deg: 41.4597029, lon_deg: -8.291, alt_m: 240.0502854901487, acceptance_radius_m: 10.0}
- {formation: oblique_stepped}
- waypoint: {lat_deg: 41.4633043, lon_deg: -8.291, alt_m: 240.1131423303708, acceptance_radius_m: 10.0}
