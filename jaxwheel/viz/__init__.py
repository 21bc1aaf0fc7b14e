"""Figures and animations of results (install with `pip install jaxwheel[viz]`).

Plots (matplotlib, Agg backend; each returns the Figure, or saves it and returns
the path when `path` is given):

- `plot_trajectory`: the dashboard of one trajectory.
- `plot_slip_curve`: the friction curve mu(v_slip), several curves overlaid.
- `plot_sweep`: lines, heatmaps and small multiples over the swept parameters of a sweep
  (`sweep_view` regrids its flat case dimension; `select_members` picks cases by parameter).
- `plot_fit`: measured versus fitted signals, true versus fitted slip curve; `plot_fit_result`
  (`jaxwheel.viz.fit`) draws every figure of a `jaxwheel fit` run with it.
- `plot`: picks one of the above for a stored file (what `jaxwheel plot` runs).

3D (no matplotlib, no JAX), one module per idea: `scene` (meshes, bodies, the `Scene`,
`combine_scenes`), `camera` (`Camera`, `follow_camera`, `chase_camera`, `fixed_camera`), `raster`
(`render_frame`), `video` (`render_animation`: .mp4, .gif, .png), `wheel3d` (`wheel_scene`) and
`vehicle3d` (`vehicle_scene`: a car or quarter car; `scene_of` picks either for a Dataset); `write_html` writes
a self-contained interactive viewer (`jaxwheel.viz.html`).

`load_result` opens a stored trajectory or sweep (NetCDF, or zarr when installed).
- `plot_dashboard` (`jaxwheel.viz.vehicle`): the dashboard of a vehicle trajectory; a quarter
  car's (`jaxwheel.viz.quarter_car`) shows travel, tire load and lift-off, and the transfer ratio.
"""

from .html import read_html_data as read_html_data
from .html import write_html as write_html
from .fit import plot_fit_result as plot_fit_result
from .plots import DASHBOARD_VARIABLES as DASHBOARD_VARIABLES
from .plots import PLOT_KINDS as PLOT_KINDS
from .plots import SLIP_PARAMETERS as SLIP_PARAMETERS
from .plots import contact_events as contact_events
from .plots import is_trajectory as is_trajectory
from .load import load_result as load_result
from .load import select_members as select_members
from .load import swept_parameters as swept_parameters
from .plots import plot as plot
from .plots import plot_fit as plot_fit
from .plots import plot_slip_curve as plot_slip_curve
from .plots import plot_trajectory as plot_trajectory
from .plots import pyplot as pyplot
from .plots import slip_curve as slip_curve
from .plots import slip_parameters as slip_parameters
from .plots import is_vehicle_trajectory as is_vehicle_trajectory
from .camera import CAMERAS as CAMERAS
from .camera import Camera as Camera
from .camera import chase_camera as chase_camera
from .camera import fixed_camera as fixed_camera
from .camera import follow_camera as follow_camera
from .raster import render_frame as render_frame
from .scene import combine_scenes as combine_scenes
from .video import render_animation as render_animation
from .vehicle3d import scene_of as scene_of
from .wheel3d import wheel_parameters as wheel_parameters
from .wheel3d import wheel_scene as wheel_scene
from .sweep import SweepView as SweepView
from .sweep import plot_sweep as plot_sweep
from .sweep import sweep_view as sweep_view
from .vehicle import plot_dashboard as plot_dashboard
from .vehicle3d import vehicle_scene as vehicle_scene
