"""The page `covana gui` serves (``streamlit run`` executes this file); see `covana.gui`."""

import streamlit as st

from covana.gui import render

render(st)
