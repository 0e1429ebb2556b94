"""Experiments: the runner (methods x scenes x seeds, local or Ray), its kill-safe result
store, and the report (statistics, tables, figures)."""
