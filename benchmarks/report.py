"""Tables, files and figures of a comparison: moved to :mod:`benchmarks.compare.report`.

Kept so that ``from benchmarks.report import fmt, plot_episode`` goes on working.
"""

from benchmarks.compare.report import (
    FIXED_FILES,
    TABLE2_COLUMNS,
    TABLE_COLUMNS,
    Column,
    console_table,
    fmt,
    metadata,
    output_files,
    plot_boxplots,
    plot_episode,
    plot_trajectories,
    remove_previous_outputs,
    table_columns,
    write_outputs,
    write_results_json,
)

__all__ = [
    "FIXED_FILES",
    "TABLE2_COLUMNS",
    "TABLE_COLUMNS",
    "Column",
    "console_table",
    "fmt",
    "metadata",
    "output_files",
    "plot_boxplots",
    "plot_episode",
    "plot_trajectories",
    "remove_previous_outputs",
    "table_columns",
    "write_outputs",
    "write_results_json",
]
