"""Reading recorded joint logs (CSV, NPZ, ROS bags) and writing logs and estimates."""

from nldob.io.bag import read_bag
from nldob.io.csv import read_csv
from nldob.io.log import JointLog
from nldob.io.npz import read_npz
from nldob.io.read import read_log
from nldob.io.writers import write_estimate, write_log

__all__ = ["JointLog", "read_bag", "read_csv", "read_log", "read_npz", "write_estimate", "write_log"]
