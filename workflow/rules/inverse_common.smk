# Helpers of inverse.smk (budmap infer): the config["inverse"] section, checked before any job runs.
import re

INVERSE = config.get("inverse", {})
INVERSE_PROFILES = INVERSE.get("profiles", {})


def _inverse_problems():
    """The scene must exist and train the scaled regressor; every profile file must exist and pass
    budmap infer's checks at inverse.sigma_nm (budmap.observation.check_profile: bad cells, a
    profile in micrometres or under 3 sigma tall or wide), before any job."""
    if not INVERSE_PROFILES:
        return []
    scene = INVERSE.get("scene")
    if scene not in SCENES:
        return [f"inverse.scene = {scene!r}: not one of the scenes {SCENE_NAMES}"]
    problems = []
    if "scaled" not in REGRESSORS:
        problems.append(
            f"inverse: the training preset {TRAINING['preset']!r} trains no 'scaled' regressor, "
            "which proposes the candidates"
        )
    from budmap.observation import ProfileError, check_profile, read_profile

    for name, path in INVERSE_PROFILES.items():
        if not Path(path).is_file():
            problems.append(f"inverse.profiles.{name} = {path!r}: file not found")
            continue
        try:
            check_profile(
                read_profile(path),
                INVERSE.get("sigma_nm", 1.0),
                where=f"inverse.profiles.{name} = {path!r}",
            )
        except ProfileError as err:
            problems.append(str(err))
    return problems


_INVERSE_PROBLEMS = _inverse_problems()
if _INVERSE_PROBLEMS:
    raise WorkflowError("invalid config:\n  " + "\n  ".join(_INVERSE_PROBLEMS))


def inverse_targets():
    if not INVERSE_PROFILES:
        return []
    return expand(
        "results/{scene}/inverse/{name}.{ext}",
        scene=INVERSE["scene"],
        name=sorted(INVERSE_PROFILES),
        ext=("json", "parquet", "png"),
    )


def inverse_profile(wildcards):
    return INVERSE_PROFILES[wildcards.name]
