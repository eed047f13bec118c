"""A report cell's column label, as `pgvar table` writes it (src/report/table.cpp, TableColumn, and the
estimator axes' tags of src/model/estimator_axes.cpp): the one copy the scripts share, so that a new
estimator axis changes one function here."""


def axis_tags(cell):
    """The estimator axes away from their defaults, e.g. "+gae0.9+disc0.99+common+norm"."""
    tags = ""
    if cell.get("gae_lambda") is not None:
        tags += "+gae%g" % cell["gae_lambda"]
    disc = cell.get("estimator_discount")
    if disc is not None and disc != cell.get("env_params", {}).get("discount", 1.0):
        tags += "+disc%g" % disc
    if cell.get("discount_weighting", "textbook") == "common":
        tags += "+common"
    if cell.get("normalize_advantages", False):
        tags += "+norm"
    if cell.get("estimator", "score_function") == "all_action":
        tags += "+all_action"
    return tags


def column(cell, constant_value=False):
    """baseline[+rtg][axis tags]; with constant_value, a constant baseline as constant(b)."""
    name = cell["baseline"]
    if constant_value and name == "constant" and "baseline_value" in cell:
        name = "constant(%g)" % cell["baseline_value"]
    return name + ("+rtg" if cell["reward_to_go"] else "") + axis_tags(cell)
