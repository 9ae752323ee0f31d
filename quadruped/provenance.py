"""What a results folder's manifest records of the software beyond the core's own (cosim.results.
package_versions): this application's distribution and the libraries its units and reports compute
with. Every batch the application builds passes it (cosim.batch.Batch.packages)."""
from __future__ import annotations

#: quadruped-cosim: the application and its body unit; exudyn: the body's multibody solver;
#: matplotlib: the reports' figures
PACKAGES = ("quadruped-cosim", "exudyn", "matplotlib")
