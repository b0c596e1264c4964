"""Named choices: equal to the strings files carry, printed as those strings."""

from lttconvoy_ros.core.vocabulary import Formulation, NeighbourKind, RobotModel, RowKind, choice


def test_choices_compare_hash_and_print_as_their_values():
    assert Formulation.STANDOFF == 'standoff' and {RobotModel.UNICYCLE: 1}.get('unicycle') == 1
    assert f'{RobotModel.CAR_LIKE}' == 'car_like' and str(Formulation.FAITHFUL) == 'faithful'
    assert RobotModel('unicycle').planar and not RobotModel.HOLONOMIC.planar


def test_choice_names_the_field_and_the_values():
    assert choice(Formulation, 'standoff', 'formulation') is None
    assert choice(RobotModel, 'tank', 'robot_model') == (
        "robot_model must be one of holonomic, unicycle, car_like, got 'tank'")


def test_row_and_neighbour_kinds_are_small_integers():
    assert [int(k) for k in NeighbourKind] == [0, 1, 2, 3]
    assert [k.label for k in RowKind] == ['target', 'keepout', 'neighbour', 'static', 'obstacle', 'arena', 'steering',
                                          'body']
