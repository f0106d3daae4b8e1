# yaml-language-server: $schema=../../geoplan/perception/perception.schema.json
# Rock perception of the Mars pack (paper Section VI-C): the camera, the segmentation
# thresholds, the feature cut points and the synthetic scenes used to test them.
# What each key means: docs/perception.md (and the schema's descriptions).
geoplan-perception: 1
plate: rock                 # the knowledge file's plate of the things segmented

camera:
  image: {width: 600, height: 480}
  pixels_per_subcell: 12    # image pixels along one rock-grid sub-cell side
  footprint: {along: 50, across: 40, offset: 10}   # the sub-cells the image covers (the mission camera's)

segmentation:
  superpixel_size: 9        # SLIC superpixel side in pixels (n_segments = pixels / size^2)
  compactness: 12           # SLIC compactness (colour against space)
  histogram_bins: 16
  ground_below: 4.0         # a superpixel whose largest z-distance to bare ground is below this is ground
  rock_above: 9.0           # a colour distance above this is rock (rock hues differ from ground)
  shadow_darker: 0.78       # normalised intensity below this fraction of the ground's, with ground hue: shadow
  vote_neighbours: 0.5      # an uncertain superpixel becomes rock when this share of its correlated neighbours is rock
  texture_correlation: 0.6  # neighbours whose intensity histograms correlate at least this much take part in the vote
  min_rock_pixels: 110      # connected rock regions smaller than this are dropped
  outline_smoothing: 1.2    # Gaussian sigma (pixels) smoothing an outline before its circularity is measured

features:
  circularity: {variable: F_circularity, cuts: [0.86, 0.955]}  # 4 pi area / perimeter^2
  size: {variable: F_size, cuts: [3.2, 8.9]}                    # area in square sub-cells
  colour: {variable: F_colour, cuts: [0.75, 1.12]}             # rock lightness / ground lightness
uv: {variable: B, cuts: [0.56, 1.15]}                           # blue / red ratio of the UV image

scene:                      # synthetic scenes (geoplan.perception.render); ranges are [low, high]
  rocks: [4, 14]            # rocks per image (free scenes; in missions the world places them)
  radius:                   # equivalent-disc radius in sub-cells, by F_size state
    small: [0.65, 0.9]
    medium: [1.15, 1.5]
    large: [1.85, 2.3]
  vertices:                 # polygon corners by F_circularity state (0: a smooth ellipse)
    angular: [3, 4]
    subrounded: [5, 5]
    rounded: [0, 0]
  lightness:                # rock lightness as a fraction of the ground's, by F_colour state
    dark: [0.5, 0.64]
    grey: [0.86, 1.0]
    light: [1.25, 1.45]
  ground_rgb: [0.62, 0.42, 0.30]   # mean colour of bare ground (0..1)
  rock_rgb: [0.60, 0.44, 0.34]     # hue of rocks before the lightness factor
  ground_texture: 0.08      # amplitude of the ground's speckle
  shadow_length: [0.3, 0.9] # cast shadow length as a multiple of the rock's radius
  shadow_darkening: [0.45, 0.6]    # ground brightness factor inside a shadow
  lighting_gradient: [0.0, 0.35]   # brightness change from one image edge to the other
  noise: [0.01, 0.03]       # standard deviation of pixel noise (0..1 scale)
  uv_ground_rgb: [0.35, 0.12, 0.10]   # colour of bare ground under the UV light
  uv_powder_rgb: [0.25, 0.30, 0.60]   # colour of UV-reflective powder under the UV light
  uv_patches:               # share of the ground covered by UV-reflective powder, by B state
    low: [0.0, 0.1]
    medium: [0.25, 0.4]
    high: [0.6, 0.8]
